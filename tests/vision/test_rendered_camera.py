"""The rendered camera: detection accuracy in clear water, detection against turbidity and the 4.6/c
visibility anchor, determinism, lamps, the image model's limits, and the edge cases of drawing."""

from __future__ import annotations

import ast
import itertools
import math
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

from uvms.vision import DockingStation, PinholeCamera
from uvms.vision._cv import require_cv2
from uvms.vision.board import MarkerBoard
from uvms.vision.optics import Daylight, Lamp, Water, water_preset
from uvms.vision.render import view_board
from uvms.vision.rendered import RenderedCamera
from uvms.vision.sensor import MONO_WEIGHTS, Sensor
from uvms.vision.views import facing_pose, random_view

cv2 = pytest.importorskip("cv2")

STATION = DockingStation.facing(np.zeros(3), 0.0)
CAMERA = PinholeCamera()
NO_SCATTER = Water((0.3, 0.2, 0.4), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
DARK = Daylight(surface_irradiance=(0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def board() -> MarkerBoard:
    return MarkerBoard.for_station(STATION)


@pytest.fixture(scope="module")
def clear(board) -> RenderedCamera:
    return RenderedCamera(CAMERA, board, water_preset("clear_ocean"))


def centre_errors_px(camera: RenderedCamera, poses, rng) -> tuple[np.ndarray, int]:
    """(errors (n, 2) of the detected centres against the ideal projection, in pixels; markers missed)."""
    errors, missed = [], 0
    for T in poses:
        detection = camera.observe(T, rng)
        ideal = CAMERA.to_pixels(camera.ideal_features(T).reshape(-1, 2))
        errors.append((detection.centers_px - ideal)[detection.found])
        missed += int(np.count_nonzero(~detection.found))
    return np.concatenate(errors), missed


def test_in_clear_water_the_centres_are_within_a_pixel_rms(clear):
    """1.5–4 m, tilted up to 25°: every marker found; RMS < 1 px (measured 0.15–0.2 px), bias < 0.1 px."""
    rng = np.random.default_rng(11)
    poses = [random_view(STATION, CAMERA, rng, (1.5, 4.0)) for _ in range(24)]
    errors, missed = centre_errors_px(clear, poses, rng)
    rms = math.sqrt(np.mean(np.sum(errors**2, axis=1)))
    bias = errors.mean(axis=0)
    print(f"centre error RMS {rms:.3f} px, bias {bias.round(3)} px over {len(errors)} markers")
    assert missed == 0
    assert rms < 1.0
    assert np.all(np.abs(bias) < 0.1)


def test_the_detection_reports_corners_and_the_found_mask(clear):
    rng = np.random.default_rng(2)
    T = facing_pose(STATION, 2.0, 10.0)
    detection = clear.observe(T, rng)
    assert detection.all_found and detection.n_found == 4 and detection.rejected_ids == ()
    P = (clear.board.corners_world() - T[:3, 3]) @ T[:3, :3]
    ideal_corners = CAMERA.to_pixels(CAMERA.project(P))
    assert (
        np.abs(detection.corners_px - ideal_corners).max() < 1.5
    )  # corners are biased inwards, centres are not
    np.testing.assert_allclose(detection.features, CAMERA.to_normalized(detection.centers_px).reshape(-1))
    # the camera moved right: the left markers (1 and 4) leave the image, NaN features, found False
    T_side = facing_pose(STATION, 1.0, 0.0, offset_camera_m=(0.42, 0.0))
    side = clear.observe(T_side, rng)
    assert side.found.tolist() == [False, True, True, False]
    assert np.isnan(side.features[[0, 1, 6, 7]]).all() and np.isfinite(side.features[2:6]).all()


def test_all_markers_are_found_at_the_docked_pose(clear):
    T = STATION.docked_camera_pose(0.5)
    detection = clear.observe(T, np.random.default_rng(0))
    assert detection.all_found
    np.testing.assert_allclose(detection.features, STATION.desired_features(CAMERA), atol=1.0 / CAMERA.fx_px)


def detection_rate(camera: RenderedCamera, distance_m: float, rng, n_views: int = 3) -> float:
    found = sum(
        camera.observe(facing_pose(STATION, distance_m, 8.0, rng.normal(size=3)), rng).n_found
        for _ in range(n_views)
    )
    return found / (4 * n_views)


def test_detection_falls_with_turbidity_consistently_with_the_visibility_anchor(board):
    """Coastal water scaled to a beam attenuation c (green), in ample daylight: markers are found at 0.4 ×
    4.6/c and lost at 1.2 × 4.6/c (the transition, measured by bench/camera.py, lies at 0.5–0.8 × 4.6/c); at a
    fixed range the detection rate falls as c grows."""
    rng = np.random.default_rng(5)
    base = water_preset("coastal")
    daylight = Daylight(depth_m=1.0)

    def camera_at(c):
        return RenderedCamera(
            CAMERA, board, base.scaled(c / base.beam_attenuation_per_m[1]), daylight=daylight
        )

    for c in (0.9, 1.8):
        camera = camera_at(c)
        visibility = camera.water.visibility_m()
        assert visibility == pytest.approx(4.6 / c)
        assert detection_rate(camera, 0.4 * visibility, rng) >= 0.9
        assert detection_rate(camera, 1.2 * visibility, rng) == 0.0
    rates = [detection_rate(camera_at(c), 2.0, rng) for c in (0.5, 1.5, 2.0, 3.0)]
    assert rates[0] == 1.0 and rates[-1] == 0.0
    assert all(a >= b for a, b in itertools.pairwise(rates))


def test_same_seed_same_image_and_features(clear):
    T = facing_pose(STATION, 2.5, 12.0, (1.0, 1.0, 0.0))
    a = clear.frame(T, np.random.default_rng(42))
    b = clear.frame(T, np.random.default_rng(42))
    c = clear.frame(T, np.random.default_rng(43))
    assert a.dtype == np.uint8 and a.shape == (480, 640)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    fa, fb = clear.detect(a).features, clear.detect(b).features
    assert np.array_equal(fa, fb)
    # the camera keeps no state between frames, and it pickles (for batch workers)
    clone = pickle.loads(pickle.dumps(clear))
    assert np.array_equal(clone.frame(T, np.random.default_rng(42)), a)
    assert np.array_equal(clone.detect(a).features, fa)


def board_centre_value(image: np.ndarray, half: int = 6) -> np.ndarray:
    """The mean over a small window at the image centre (the white middle of the board when facing it)."""
    h, w = image.shape[:2]
    return image[h // 2 - half : h // 2 + half, w // 2 - half : w // 2 + half].astype(float).mean(axis=(0, 1))


def test_lamp_light_falls_as_the_inverse_square_of_distance(board):
    """One lamp at the camera, in the dark: the board's brightness ∝ 1/z² in clear air (8-bit image, fixed
    exposure), and ∝ e^{−2 β_D z}/z² in absorbing water (to the board and back)."""
    lamp = Lamp((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), beam_exponent=2.0, intensity=(1.0, 1.0, 1.0))
    # a fixed exposure that puts the white board (ρ = 0.85) 1 m away at 90 % of full scale: k = S τ / N_fw
    sensor = Sensor(noise=False, auto_exposure=False, exposure=(0.9 / 0.85) * 1e4 / 5e6)
    air = RenderedCamera(CAMERA, board, water_preset("none"), [lamp], DARK, sensor)
    z = np.array([1.0, 1.5, 2.0])
    values = np.array([board_centre_value(air.frame(facing_pose(STATION, d), None)) for d in z])
    np.testing.assert_allclose(values / values[0], (z[0] / z) ** 2, rtol=0.01)
    assert values[0] == pytest.approx(0.9 * 255, abs=1.0)
    water = RenderedCamera(CAMERA, board, NO_SCATTER, [lamp], DARK, Sensor(color="rgb", noise=False))
    radiance = np.array([board_centre_value(water.radiance(facing_pose(STATION, d))) for d in z])
    expected = 0.85 * np.exp(-2.0 * np.outer(z, NO_SCATTER.beta_direct_per_m)) / z[:, None] ** 2
    np.testing.assert_allclose(radiance, expected, rtol=2e-3)


def test_the_direct_signal_decays_as_exp_minus_beta_d_z(board):
    """Daylit board, absorbing water without scattering (no veil, no blur): per channel, the white board's
    radiance is ρ E_d e^{−β_D z}, whatever the range's inverse square (an extended surface keeps its
    radiance)."""
    camera = RenderedCamera(
        CAMERA, board, NO_SCATTER, (), Daylight(depth_m=3.0), Sensor(color="rgb", noise=False)
    )
    for d in (1.0, 2.0, 4.0):
        value = board_centre_value(camera.radiance(facing_pose(STATION, d)), half=3)
        np.testing.assert_allclose(value, 0.85 * np.exp(-d * NO_SCATTER.beta_direct_per_m), rtol=5e-4)


def test_far_away_the_board_vanishes_into_the_veiling_light(board):
    """Backscatter saturates at B∞: the board's contrast against open water falls towards 0 with range, and at
    20 attenuation lengths the board is the background."""
    camera = RenderedCamera(
        CAMERA, board, water_preset("coastal"), (), Daylight(depth_m=5.0), Sensor(color="rgb", noise=False)
    )
    veil = camera.water.veiling_light(camera.daylight)
    background = camera.radiance(facing_pose(STATION, 2.0, 0.0, offset_camera_m=(5.0, 0.0)))
    np.testing.assert_allclose(background, np.broadcast_to(veil, background.shape), rtol=1e-5)
    contrasts = []
    for d in (1.0, 4.0, 10.0, 20.0 / 0.398):
        centre = board_centre_value(camera.radiance(facing_pose(STATION, d)), half=1)
        contrasts.append(np.abs(centre - veil).max() / veil.max())
    assert all(a > b for a, b in itertools.pairwise(contrasts))
    assert contrasts[-1] < 1e-6


def test_mono_is_the_luma_of_rgb(board):
    lamps = [Lamp((0.2, 0.0, 0.0), intensity=(1.0, 0.6, 0.3))]
    kw = {
        "water": water_preset("none"),
        "lamps": lamps,
        "daylight": Daylight(surface_irradiance=(0.2, 0.3, 0.4)),
    }
    mono = RenderedCamera(CAMERA, board, sensor=Sensor(noise=False), **kw)
    rgb = RenderedCamera(CAMERA, board, sensor=Sensor(color="rgb", noise=False), **kw)
    T = facing_pose(STATION, 1.2, 15.0, (1.0, 0.5, 0.0))
    np.testing.assert_allclose(
        mono.radiance(T), rgb.radiance(T) @ np.array(MONO_WEIGHTS), rtol=1e-5, atol=1e-7
    )
    image = rgb.frame(T, None)
    assert image.shape == (480, 640, 3) and rgb.detect(image).all_found


def test_the_coarse_grid_is_fine_enough(board):
    """The smooth terms (lamp light and backscatter, ranges) on the default 16 px grid against an 8 px grid,
    with two narrow lamps (24° to half power) lighting a board 1 m away: within 2.5 % of the image's peak
    (against a 4 px grid: 1.8 % for 16 px, 0.6 % for 8 px)."""
    lamps = [Lamp((0.25, 0.0, 0.0), beam_exponent=8.0), Lamp((-0.25, 0.0, 0.0), beam_exponent=8.0)]
    kw = {"water": water_preset("coastal"), "lamps": lamps, "daylight": DARK, "sensor": Sensor(noise=False)}
    coarse = RenderedCamera(CAMERA, board, **kw)
    fine = RenderedCamera(CAMERA, board, grid_step_px=8, **kw)
    T = facing_pose(STATION, 1.0, 20.0)
    a, b = coarse.radiance(T), fine.radiance(T)
    assert np.abs(a - b).max() < 0.025 * b.max()


def test_mip_levels_and_supersampling_follow_the_range(board):
    levels = [view_board(board, CAMERA, facing_pose(STATION, d)) for d in (0.5, 1.0, 3.0, 12.0)]
    assert [v.supersample for v in levels] == [
        1,
        2,
        2,
        2,
    ]  # magnified at 0.5 m: one bilinear sample per pixel
    assert [v.mip_level for v in levels] == sorted(v.mip_level for v in levels)
    assert levels[0].mip_level == 0 and levels[-1].mip_level >= 3


def test_a_board_out_of_sight_leaves_open_water(clear):
    background = clear.formation.background()[..., 0].mean()
    away = facing_pose(STATION, 2.0, 180.0)  # looking away from the face
    behind = np.array(STATION.docked_camera_pose(2.0))
    behind[:3, 3] -= 4.0 * STATION.rotation[:, 0]  # 2 m behind the face, looking the same way: at nothing
    behind_looking_back = facing_pose(STATION, 2.0, 180.0)
    behind_looking_back[:3, 3] -= 4.0 * STATION.rotation[:, 0]  # 2 m behind the face, looking at its back
    for T in (away, behind, behind_looking_back):
        radiance = clear.radiance(T)
        np.testing.assert_allclose(radiance, background, rtol=1e-5)
        assert clear.observe(T, np.random.default_rng(0)).n_found == 0


def test_a_board_reaching_behind_the_camera_is_clipped(clear):
    """The camera 5 cm from the face, turned 80°: the board crosses the camera's plane, and only its part in
    front of the camera is drawn (a plain homography would also draw the part behind, mirrored)."""
    background = clear.formation.background()[..., 0].mean()
    T = facing_pose(STATION, 0.05, 80.0)  # turned about camera y: the board's left half is behind the camera
    view = view_board(clear.board, CAMERA, T)
    assert view.in_front and view.outline_px[:, 0].max() < 320.0
    radiance = clear.radiance(T)
    assert np.all(np.isfinite(radiance))
    assert radiance[:, :290].mean() > 2 * background
    np.testing.assert_allclose(radiance[:, 330:], background, rtol=1e-4)
    corner = view_board(clear.board, CAMERA, facing_pose(STATION, 0.05, 80.0, (1.0, 1.0, 0.0)))
    assert corner.outline_px.shape == (3, 2)  # three corners behind the camera: a triangle is left


def test_without_opencv_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(ImportError, match=r"uvms\[vision\]"):
        require_cv2()


def test_no_vision_module_imports_opencv_at_import_time():
    """``import uvms.vision`` works without OpenCV: cv2 is imported only inside functions
    (uvms.vision._cv)."""
    folder = Path(require_cv2.__code__.co_filename).parent
    for path in folder.glob("*.py"):
        for node in ast.parse(path.read_text()).body:
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else ([node.module] if isinstance(node, ast.ImportFrom) else [])
            )
            assert "cv2" not in names, f"{path.name} imports cv2 at module level"
