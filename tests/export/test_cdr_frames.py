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
