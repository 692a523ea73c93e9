"""Pinhole camera, visibility errors and the docking station's docked view (docs/vehicle-model.md §4)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from uvms.errors import ConfigError, VisibilityError
from uvms.spatial import rotation_about_axis, transform
from uvms.vision import DockingStation, PinholeCamera, square_marker_offsets


@pytest.fixture
def camera() -> PinholeCamera:
    return PinholeCamera()


def test_defaults_are_vehicle_md(camera):
    assert (camera.width_px, camera.height_px) == (640, 480)
    assert (camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px) == (500.0, 500.0, 320.0, 240.0)


def test_projection_and_pixel_round_trip():
    camera = PinholeCamera(fx_px=480.0, fy_px=520.0, cx_px=300.0, cy_px=250.0)
    rng = np.random.default_rng(5)
    P = np.c_[rng.uniform(-1, 1, (50, 2)), rng.uniform(0.2, 5.0, 50)]
    xy = camera.project(P)
    np.testing.assert_allclose(xy, P[:, :2] / P[:, 2:3], rtol=1e-15)
    uv = camera.to_pixels(xy)
    np.testing.assert_allclose(uv[:, 0], 480.0 * xy[:, 0] + 300.0, rtol=1e-15)
    np.testing.assert_allclose(uv[:, 1], 520.0 * xy[:, 1] + 250.0, rtol=1e-15)
    np.testing.assert_allclose(camera.to_normalized(uv), xy, rtol=0, atol=1e-15)
    np.testing.assert_allclose(camera.to_pixels(camera.to_normalized(uv)), uv, rtol=0, atol=1e-12)


def test_observe_agrees_with_the_pose():
    camera = PinholeCamera()
    rng = np.random.default_rng(9)
    R = rotation_about_axis(np.array([0.3, -0.4, 0.866]) / np.linalg.norm([0.3, -0.4, 0.866]), 0.8)
    T = transform(R, np.array([1.0, -2.0, 3.0]))
    P_camera = np.c_[rng.uniform(-0.3, 0.3, (6, 2)), rng.uniform(1.0, 3.0, 6)]
    P_world = (T @ np.c_[P_camera, np.ones(6)].T).T[:, :3]
    obs = camera.observe(T, P_world)
    np.testing.assert_allclose(obs.points_camera, P_camera, atol=1e-12)
    np.testing.assert_allclose(obs.depth_m, P_camera[:, 2], atol=1e-12)
    np.testing.assert_allclose(obs.normalized, camera.project(P_camera), atol=1e-12)
    np.testing.assert_allclose(obs.pixels, camera.to_pixels(obs.normalized), atol=1e-9)
    np.testing.assert_array_equal(obs.features, obs.normalized.reshape(-1))
    assert not obs.normalized.flags.writeable
    assert camera.visible(T, P_world)


def test_marker_behind_the_camera_raises_with_index_and_time(camera):
    T = np.eye(4)
    P = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.1, -0.12], [0.1, 0.1, 1.0]])
    with pytest.raises(VisibilityError) as info:
        camera.observe(T, P, t=4.2)
    message = str(info.value)
    assert "marker 3 is behind the camera (Z = -0.120 m) at t = 4.200 s" in message
    assert info.value.marker == 3 and info.value.t == 4.2
    assert not camera.visible(T, P)
    # closer than min_depth_m but in front: reported as too close, without a time when none is given
    P[2] = [0.0, 0.001, 0.02]
    with pytest.raises(VisibilityError, match=r"marker 3 is too close to the camera \(Z = 0.020 m") as info:
        camera.observe(T, P)
    assert info.value.t is None and " at t = " not in str(info.value)
    assert camera.visible(T, P, min_depth_m=0.01)


def test_marker_outside_the_image_raises_with_index_and_time(camera):
    T = np.eye(4)
    # marker 2 at u = 500·0.7626 + 320 = 701.3 px: right of the 640 px image
    P = np.array([[0.0, 0.0, 1.0], [0.7626, -0.08, 1.0], [0.0, 0.1, 1.0], [0.1, 0.1, 1.0]])
    with pytest.raises(VisibilityError) as info:
        camera.observe(T, P, t=4.2)
    assert "marker 2 left the image at (701.3, 200.0) px at t = 4.200 s" in str(info.value)
    assert info.value.marker == 2 and info.value.t == 4.2
    assert not camera.visible(T, P)


def test_margin(camera):
    T = np.eye(4)
    P = np.array([[(5.0 - 320.0) / 500.0, 0.0, 1.0]])  # u = 5 px
    assert camera.visible(T, P)
    assert not camera.visible(T, P, margin_px=10.0)
    with pytest.raises(VisibilityError, match="marker 1 left the image"):
        camera.observe(T, P, margin_px=10.0)
    for u_px, v_px in ((635.0, 240.0), (320.0, 5.0), (320.0, 475.0)):
        P = np.array([[(u_px - 320.0) / 500.0, (v_px - 240.0) / 500.0, 1.0]])
        assert camera.visible(T, P) and not camera.visible(T, P, margin_px=10.0)
    assert not camera.visible(T, np.array([[0.65, 0.0, 1.0]]))  # u = 645 px


def test_pixel_noise_statistics(camera):
    xy = np.zeros((20000, 2))
    noisy = camera.add_pixel_noise(xy, 0.8, np.random.default_rng(1))
    error_px = camera.to_pixels(noisy) - camera.to_pixels(xy)
    np.testing.assert_allclose(error_px.std(axis=0), [0.8, 0.8], rtol=0.03)
    np.testing.assert_allclose(error_px.mean(axis=0), [0.0, 0.0], atol=0.03)
    np.testing.assert_array_equal(noisy, camera.add_pixel_noise(xy, 0.8, np.random.default_rng(1)))
    np.testing.assert_array_equal(camera.add_pixel_noise(xy, 0.0, np.random.default_rng(1)), xy)
    assert np.all(xy == 0.0)  # input untouched


def test_invalid_camera_is_a_config_error():
    with pytest.raises(ConfigError) as info:
        PinholeCamera(fx_px=0.0)
    assert info.value.field == "camera.fx_px"


# -- docking station -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("yaw_rad", [0.0, 0.7, -2.5])
def test_facing_station_frame(yaw_rad):
    station = DockingStation.facing([5.0, 2.0, 10.0], yaw_rad)
    R = station.rotation
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    normal = [math.cos(yaw_rad), math.sin(yaw_rad), 0.0]
    np.testing.assert_allclose(station.face_normal_world, normal, atol=1e-15)
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, 1.0], atol=1e-15)  # z_station down
    markers = station.markers_world()
    # the markers lie in the face plane and form a square of side 0.30 m centred on the connector
    np.testing.assert_allclose((markers - station.position_m) @ station.face_normal_world, 0.0, atol=1e-15)
    np.testing.assert_allclose(markers.mean(axis=0), station.position_m, atol=1e-15)
    distances = sorted(np.linalg.norm(a - b) for a, b in itertools.combinations(markers, 2))
    np.testing.assert_allclose(distances, [0.3] * 4 + [0.3 * math.sqrt(2)] * 2, rtol=1e-12)


@pytest.mark.parametrize("yaw_rad", [0.0, 0.7, -2.5])
def test_docked_view_is_the_expected_square(camera, yaw_rad):
    station = DockingStation.facing([5.0, 2.0, 10.0], yaw_rad)
    T = station.docked_camera_pose(0.5)
    R = T[:3, :3]
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], -station.face_normal_world, atol=1e-15)  # looking at the face
    np.testing.assert_allclose(T[:3, 3], station.position_m + 0.5 * station.face_normal_world, atol=1e-15)
    obs = camera.observe(T, station.markers_world())
    np.testing.assert_allclose(station.desired_features(camera, 0.5), obs.features, atol=1e-15)
    # 150 px from the principal point (side 0.30 m, Z* = 0.5 m, f = 500 px), clockwise from the top left
    np.testing.assert_allclose(obs.pixels, [[170, 90], [470, 90], [470, 390], [170, 390]], atol=1e-9)
    np.testing.assert_allclose(obs.depth_m, 0.5, atol=1e-15)
    np.testing.assert_allclose(station.desired_depths_m(0.5), obs.depth_m, atol=1e-15)
    # upright image: the markers above the connector (world up, smaller z) are at the top of the image
    markers = station.markers_world()
    upper = markers[:, 2] < station.position_m[2]
    assert np.all(obs.pixels[upper, 1] < camera.cy_px) and np.all(obs.pixels[~upper, 1] > camera.cy_px)


def test_general_station_desired_features(camera):
    R = rotation_about_axis(np.array([0.0, 0.6, 0.8]), 0.4)
    station = DockingStation(np.array([1.0, 2.0, 3.0]), R, square_marker_offsets(0.4))
    np.testing.assert_allclose(
        camera.to_pixels(station.desired_features(camera, 1.0).reshape(4, 2)),
        [[220, 140], [420, 140], [420, 340], [220, 340]],
        atol=1e-9,
    )


def test_desired_depths_of_markers_off_the_face_plane(camera):
    # a two-layer layout: markers 0.05 m in front of and 0.1 m behind the face
    offsets = square_marker_offsets(0.3) + np.array([[0.05, 0, 0], [0.0, 0, 0], [-0.1, 0, 0], [0.0, 0, 0]])
    station = DockingStation(
        np.array([1.0, 2.0, 3.0]), rotation_about_axis(np.array([0.0, 0.0, 1.0]), 1.0), offsets
    )
    obs = station.desired_observation(camera, 0.6)
    np.testing.assert_allclose(station.desired_depths_m(0.6), obs.depth_m, atol=1e-15)
    np.testing.assert_allclose(obs.depth_m, [0.55, 0.6, 0.7, 0.6], atol=1e-15)


def test_invalid_station_is_a_config_error():
    with pytest.raises(ConfigError) as info:
        DockingStation(np.zeros(3), rotation=np.diag([1.0, 1.0, -1.0]))
    assert info.value.field == "dock.rotation"
    with pytest.raises(ConfigError) as info:
        DockingStation(np.zeros(3), marker_offsets_m=np.zeros((3, 3)))
    assert info.value.field == "dock.marker_offsets_m"
