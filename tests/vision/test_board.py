"""The marker board: its markers are at the station's feature points, its texture decodes, its configuration
errs clearly."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uvms.errors import ConfigError
from uvms.vision import DockingStation
from uvms.vision.board import (
    DEFAULT_MARKER_SIZE_M,
    MAX_MIP_LEVEL,
    MarkerBoard,
    dictionary_names,
    marker_dictionary,
)

cv2 = pytest.importorskip("cv2")

STATION = DockingStation.facing(np.zeros(3), 0.0)


@pytest.fixture(scope="module")
def board() -> MarkerBoard:
    return MarkerBoard.for_station(STATION)


def test_the_marker_centres_are_the_station_features(board):
    station = STATION
    np.testing.assert_allclose(board.centers_world(), station.markers_world(), atol=1e-15)
    assert board.dictionary == "apriltag_36h11" and board.marker_size_m == DEFAULT_MARKER_SIZE_M
    assert board.marker_ids.tolist() == [0, 1, 2, 3]
    # the corners surround each centre, top left first, clockwise as seen upright (x_b right, y_b down)
    c = board.corners_board_m() - board.centers_board_m[:, None, :]
    h = DEFAULT_MARKER_SIZE_M / 2
    np.testing.assert_allclose(c[0], [[-h, -h], [h, -h], [h, h], [-h, h]])


def test_the_board_is_seen_upright_from_the_docked_pose(board):
    """The board frame is the docked camera's: the board's x, y axes are the image's right and down."""
    station = STATION
    T = station.docked_camera_pose(1.0)
    R_camera_board = T[:3, :3].T @ board.T_world_board[:3, :3]
    np.testing.assert_allclose(R_camera_board, np.eye(3), atol=1e-15)


def test_the_texture_decodes_to_the_ids_at_their_centres(board):
    """The level-0 texture itself, read by the detector, has each id where the board says its centre is."""
    texture = cv2.copyMakeBorder(board.mip_levels[0], 32, 32, 32, 32, cv2.BORDER_CONSTANT, value=255)
    detector = cv2.aruco.ArucoDetector(marker_dictionary(board.dictionary), cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(texture)
    assert sorted(ids.ravel().tolist()) == [0, 1, 2, 3]
    S = board.texel_to_board(0)
    for quad, marker_id in zip(corners, ids.ravel()):
        # OpenCV's corners lie on the black square's outer pixels; their mean is the centre in either
        # convention
        ij = quad.reshape(4, 2).mean(axis=0) - 32
        xy = S[:2, :2] @ ij + S[:2, 2]
        np.testing.assert_allclose(xy, board.centers_board_m[marker_id], atol=0.5 / board.texels_per_m)


def test_the_mip_levels_halve_and_the_texture_is_a_whole_number_of_granules(board):
    shapes = [level.shape for level in board.mip_levels]
    assert len(shapes) == MAX_MIP_LEVEL + 1
    assert all(s % 2**MAX_MIP_LEVEL == 0 for s in shapes[0])
    assert all(b == (a[0] // 2, a[1] // 2) for a, b in itertools.pairwise(shapes))
    assert board.mip_levels[0].dtype == np.uint8 and not board.mip_levels[0].flags.writeable


def test_another_dictionary_size_and_ids():
    board = MarkerBoard.for_station(
        STATION, dictionary="DICT_4X4_50", marker_size_m=0.1, marker_ids=(7, 3, 12, 40)
    )
    assert board.dictionary == "DICT_4X4_50" and board.marker_size_m == 0.1
    texture = cv2.copyMakeBorder(board.mip_levels[0], 32, 32, 32, 32, cv2.BORDER_CONSTANT, value=255)
    detector = cv2.aruco.ArucoDetector(marker_dictionary("4x4_50"), cv2.aruco.DetectorParameters())
    _, ids, _ = detector.detectMarkers(texture)
    assert sorted(ids.ravel().tolist()) == [3, 7, 12, 40]
    assert "apriltag_36h11" in dictionary_names() and "aruco_original" in dictionary_names()


def test_a_board_off_the_default_square():
    """Five markers, the fifth off the texel grid: it is drawn with a sub-texel shift, its black square
    centred on its centre to within a texel."""
    offsets = np.array(
        [[0.0, 0.2, -0.2], [0.0, -0.2, -0.2], [0.0, -0.2, 0.2], [0.0, 0.2, 0.2], [0.0, 0.0123, 0.0]]
    )
    station = DockingStation(np.zeros(3), np.eye(3), offsets)
    board = MarkerBoard.for_station(station, marker_size_m=0.12)
    np.testing.assert_allclose(board.centers_world(), station.markers_world(), atol=1e-15)
    ink = board.mip_levels[0].astype(float)
    S = board.texel_to_board(0)
    j, i = np.mgrid[: ink.shape[0], : ink.shape[1]]
    x = S[0, 0] * i + S[0, 2]
    y = S[1, 1] * j + S[1, 2]
    centre = board.centers_board_m[4]
    near = (np.abs(x - centre[0]) < 0.09) & (np.abs(y - centre[1]) < 0.09)
    black = (255.0 - ink) * near
    # the black square's border is symmetric about the centre, its bits are not: compare the border's outer
    # edge
    cols = np.flatnonzero(black.sum(axis=0) > 0)
    rows = np.flatnonzero(black.sum(axis=1) > 0)
    width = 0.12 * board.texels_per_m
    assert abs(len(cols) - width) <= 2 and abs(len(rows) - width) <= 2
    edge_x = np.average(x[0, cols[[0, -1]]])
    edge_y = np.average(y[rows[[0, -1]], 0])
    assert (
        abs(edge_x - centre[0]) < 1.0 / board.texels_per_m
        and abs(edge_y - centre[1]) < 1.0 / board.texels_per_m
    )


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"dictionary": "apriltag_99h99"}, "dock.marker_dictionary"),
        ({"marker_size_m": 0.29}, "dock.marker_size_m"),
        ({"marker_size_m": -1.0}, "dock.marker_size_m"),
        ({"marker_ids": (0, 1, 1, 2)}, "dock.marker_ids"),
        ({"marker_ids": (0, 1, 2, 600)}, "dock.marker_ids"),
        ({"margin_m": 0.001}, "dock.board_margin_m"),
    ],
)
def test_configuration_errors_name_the_field(kwargs, field):
    with pytest.raises(ConfigError) as info:
        MarkerBoard.for_station(STATION, **kwargs)
    assert info.value.field == field


def test_markers_off_one_plane_are_refused():
    offsets = np.array([[0.0, 0.15, -0.15], [0.0, -0.15, -0.15], [0.05, -0.15, 0.15], [0.0, 0.15, 0.15]])
    with pytest.raises(ConfigError, match="one flat board") as info:
        MarkerBoard.for_station(DockingStation(np.zeros(3), np.eye(3), offsets))
    assert info.value.field == "dock.marker_offsets_m"
