"""The building blocks of the bag: the CDR layouts write exactly rosbags' bytes; the frame maps of REP 103."""

from __future__ import annotations

import numpy as np
import pytest

from uvms.export.cdr import FixedLayout
from uvms.export.frames import R_ENU_NED, R_FRD_FLU, body_pose_enu_flu, quaternions_xyzw, relative_pose_flu
from uvms.export.ros import probe_header, rosbags
from uvms.spatial import quat_to_rotation


def _random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    return np.stack([quat_to_rotation(x / np.linalg.norm(x)) for x in q])


def test_a_fixed_layout_writes_the_bytes_rosbags_writes(rng):
    rb = rosbags()
    T, ts = rb.T, rb.ts

    def build(v):
        return T.TFMessage(transforms=[T.TransformStamped(
            header=probe_header(T, v, f"parent{k}"), child_frame_id=f"child_{k}",
            transform=T.Transform(translation=T.Vector3(x=v.f8(f"{k}x"), y=v.f8(f"{k}y"), z=v.f8("z")),
                                  rotation=T.Quaternion(x=0.0, y=0.0, z=0.0, w=v.f8(f"{k}w"))))
            for k in range(3)])

    layout = FixedLayout(ts, T.TFMessage.__msgtype__, build)
    n = 7
    columns = {name: rng.normal(size=n) for name in layout.kinds if layout.kinds[name] == "f8"}
    columns.update(sec=rng.integers(0, 2**31, n), nanosec=rng.integers(0, 10**9, n))
    rows = layout.encode(columns)
    assert rows.shape == (n, layout.size) and len(layout.offsets["z"]) == 3 and len(layout.offsets["sec"]) == 3
    for i in range(n):
        message = layout.message({k: c[i] for k, c in columns.items()})
        assert rows[i].tobytes() == bytes(ts.serialize_cdr(message, T.TFMessage.__msgtype__))


def test_a_message_whose_length_depends_on_a_value_is_refused():
    rb = rosbags()
    T = rb.T
    with pytest.raises(ValueError, match="length"):
        FixedLayout(rb.ts, T.String.__msgtype__, lambda v: T.String(data="x" if v.i4("n") == 0 else "xy"))


def test_the_world_and_body_maps_are_proper_rotations_of_rep_103():
    for R in (R_ENU_NED, R_FRD_FLU):
        assert np.allclose(R @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    north_east_down = np.eye(3)
    assert np.allclose(R_ENU_NED @ north_east_down, [[0, 1, 0], [1, 0, 0], [0, 0, -1]])  # north is ENU's y
    # a body level and facing north: its FLU frame in ENU has x north (ENU y), y west (−x), z up
    R, p = body_pose_enu_flu(np.eye(3)[None], np.array([[1.0, 2.0, 3.0]]))
    assert np.allclose(R[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]]) and np.allclose(p[0], [2.0, 1.0, -3.0])


def test_relative_poses_compose_with_the_world_poses(rng):
    Ra, Rb = _random_rotations(rng, 5), _random_rotations(rng, 5)
    pa, pb = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    R_ab, p_ab = relative_pose_flu(Ra, pa, Rb, pb)
    Rwa, pwa = body_pose_enu_flu(Ra, pa)
    Rwb, pwb = body_pose_enu_flu(Rb, pb)
    assert np.allclose(Rwa @ R_ab, Rwb, atol=1e-14)
    assert np.allclose(pwa + (Rwa @ p_ab[..., None])[..., 0], pwb, atol=1e-14)


def test_quaternions_round_trip_with_w_last_and_non_negative(rng):
    R = np.concatenate([_random_rotations(rng, 200), np.diag([1.0, -1.0, -1.0])[None],
                        np.diag([-1.0, 1.0, -1.0])[None], np.diag([-1.0, -1.0, 1.0])[None], np.eye(3)[None]])
    q = quaternions_xyzw(R)
    assert np.all(q[:, 3] >= 0.0) and np.allclose(np.linalg.norm(q, axis=1), 1.0)
    back = np.stack([quat_to_rotation(np.array([w, x, y, z])) for x, y, z, w in q])  # uvms: w first
    assert np.allclose(back, R, atol=1e-14)


def test_the_tree_of_every_packaged_vehicle_composes_to_its_link_poses(vehicle, rng):
    """world → base_link → root → ... from the URDF's static joints and the moving transforms gives every link's
    pose (NED/FRD back from ENU/FLU), the camera's and every propeller's position."""
    from uvms.dynamics import frame_pose, link_poses
    from uvms.export.robot import BASE_FRAME, WORLD_FRAME, RobotTree, camera_poses, link_poses_of
    from uvms.model.urdf_export import to_urdf

    d = vehicle.description
    tree = RobotTree(vehicle, to_urdf(vehicle))
    q = vehicle.neutral_configuration()
    q[:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(-1.0, 1.0, size=vehicle.n_joints)
    T_links = link_poses_of(vehicle, q[None])
    edges = {e.child: e for e in tree.static_transforms() + tree.moving_transforms(T_links)}
    assert len(edges) == len(tree.static_transforms()) + len(tree.moving_transforms(T_links))  # one parent each

    def pose(frame):
        if frame == WORLD_FRAME:
            return np.eye(4)
        e = edges[frame]
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = e.R[0], e.p[0]
        return pose(e.parent) @ T

    def ned(T, body=True):
        out = np.eye(4)
        out[:3, :3] = R_ENU_NED @ T[:3, :3] @ (R_FRD_FLU if body else np.eye(3))
        out[:3, 3] = R_ENU_NED @ T[:3, 3]
        return out

    expected = link_poses(vehicle, q)
    for b, link in enumerate(d.links):
        assert np.abs(ned(pose(link.name)) - expected[b]).max() < 1e-12
    assert np.abs(ned(pose(BASE_FRAME)) - frame_pose(vehicle, q, "base")).max() < 1e-12
    camera = frame_pose(vehicle, q, "camera")
    assert np.abs(ned(pose("camera_optical"), body=False) - camera).max() < 1e-12
    assert np.abs(camera_poses(vehicle, T_links)[0] - camera).max() < 1e-12
    for th in d.thrusters:
        p = expected[th.link][:3, :3] @ th.position_m + expected[th.link][:3, 3]
        assert np.abs(ned(pose(f"{th.name}_propeller"))[:3, 3] - p).max() < 1e-12


def test_every_shape_of_a_scene_becomes_markers_in_enu():
    from uvms.export.markers import CONE_SEGMENTS, environment_markers

    T = rosbags().T
    scene = {"bodies": [
        {"name": "ball", "shape": "sphere", "position_m": [1.0, 2.0, 3.0], "radius_m": 0.5},
        {"name": "crate", "shape": "box", "position_m": [0.0, 0.0, 1.0], "half_extents_m": [0.1, 0.2, 0.3]},
        {"name": "pipe", "shape": "capsule", "position_m": [0.0, 0.0, 0.0], "radius_m": 0.1, "half_length_m": 1.0},
        {"name": "seabed", "shape": "plane", "position_m": [0.0, 0.0, 10.0],
         "rotation": [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]},
        {"name": "funnel", "shape": "cone", "position_m": [-3.0, 0.0, 0.0], "seat_radius_m": 0.04,
         "mouth_radius_m": 0.15, "depth_m": 0.12}],
        "markers_world_m": [[-3.0, 0.1, 0.1], [-3.0, -0.1, 0.1]], "docked_camera_position_m": [-2.5, 0.0, 0.0],
        "obstacle": {"center_m": [1.0, 2.0, 3.0], "radius_m": 0.5, "d_min_m": 0.8}}
    markers = environment_markers(T, scene, 5, "world", around_ned=np.array([[0.0, 0.0, 0.0], [4.0, 2.0, 1.0]]))
    kinds = [(m.ns, m.type) for m in markers.markers]
    M = T.Marker
    assert kinds == [("bodies", M.SPHERE), ("bodies", M.CUBE), ("bodies", M.CYLINDER), ("bodies", M.SPHERE),
                     ("bodies", M.SPHERE), ("bodies", M.CUBE), ("bodies", M.TRIANGLE_LIST),
                     ("station", M.SPHERE_LIST), ("targets", M.SPHERE), ("targets", M.SPHERE)]
    ball, seabed, funnel = markers.markers[0], markers.markers[5], markers.markers[6]
    assert [ball.pose.position.x, ball.pose.position.y, ball.pose.position.z] == [2.0, 1.0, -3.0]
    assert seabed.pose.position.z == pytest.approx(-10.0 - 0.01) and seabed.scale.x >= 10.0
    top = seabed.pose.orientation  # the seabed's solid side is below: its +z is ENU's up
    R_top = quat_to_rotation(np.array([top.w, top.x, top.y, top.z]))
    assert np.allclose(R_top[:, 2], [0.0, 0.0, 1.0])
    assert len(funnel.points) == 6 * CONE_SEGMENTS
    assert [m.id for m in markers.markers if m.ns == "bodies"] == list(range(7))
    assert all(m.header.stamp.nanosec == 5 and m.header.frame_id == "world" for m in markers.markers)
