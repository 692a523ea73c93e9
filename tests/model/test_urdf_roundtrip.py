"""Export and read back: every packaged vehicle, in both dialects, TOML → URDF → TOML reproduces M and the
nonlinear effects (C, D, g and the quadratic drag) to 1e-9, with and without ``quadratic_drag``; and Pinocchio's
``buildModelFromXML`` on the exported URDF (free-flyer root) gives the same rigid M (CRBA), gravity and frame
poses, once its FLU frames are turned to uvms's FRD ones (x kept, y and z negated, for the world too: Pinocchio's
z-up world is NED turned by π about north)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from helpers import PACKAGED_VEHICLES
from helpers import assert_close, random_state

from uvms import dynamics as dyn
from uvms import load_vehicle
from uvms.model import layout as K
from uvms.model.toml_export import to_toml
from uvms.model.urdf_export import CAMERA_LINK, to_urdf
from uvms.model.vehicle import VehicleModel

DIALECTS = ("uuv", "gz")
RTOL = 1e-9
F = np.diag([1.0, -1.0, -1.0])


def exported(model, hydro, tmp_path):
    path = tmp_path / f"{model.name}-{hydro}.urdf"
    path.write_text(to_urdf(model, hydro))
    return path


def states(model, n=12, seed=5):
    rng = np.random.default_rng(seed)
    return [random_state(model, rng) for _ in range(n)]


def assert_same_dynamics(a, b, what):
    for quadratic in (False, True):
        ma, mb = a.with_options(quadratic_drag=quadratic), b.with_options(quadratic_drag=quadratic)
        for q, zeta in states(ma):
            for name, x, y in zip("MCDg", dyn.dynamics_terms(ma, q, zeta), dyn.dynamics_terms(mb, q, zeta)):
                assert_close(y, x, RTOL, what=f"{what}: {name} (quadratic_drag={quadratic})")
            assert_close(dyn.nonlinear_effects(mb, q, zeta), dyn.nonlinear_effects(ma, q, zeta), RTOL,
                         what=f"{what}: h (quadratic_drag={quadratic})")


@pytest.mark.parametrize("hydro", DIALECTS)
@pytest.mark.parametrize("name", PACKAGED_VEHICLES)
def test_toml_urdf_toml_round_trip(name, hydro, tmp_path):
    original = load_vehicle(name)
    from_urdf = load_vehicle(exported(original, hydro, tmp_path))
    assert_same_dynamics(original, from_urdf, f"{name} → URDF ({hydro})")
    toml = tmp_path / f"{name}.toml"
    toml.write_text(to_toml(from_urdf))
    back = load_vehicle(toml)
    assert_same_dynamics(original, back, f"{name} → URDF ({hydro}) → TOML")
    d0, d1 = original.description, back.description
    assert back.frame_names == original.frame_names
    assert [t.name for t in d1.thrusters] == [t.name for t in d0.thrusters]
    for t0, t1 in zip(d0.thrusters, d1.thrusters):
        assert (t1.max_thrust_N, t1.reverse_limit_N, t1.time_constant_s) == (
            t0.max_thrust_N, t0.reverse_limit_N, t0.time_constant_s)
        assert_close(t1.position_m, t0.position_m, 1e-12, what=t0.name)
        assert_close(t1.direction, t0.direction, 1e-12, what=t0.name)
    assert [s.name for s in d1.shapes] == [s.name for s in d0.shapes]
    for s0, s1 in zip(d0.shapes, d1.shapes):
        assert type(s1.shape) is type(s0.shape) and s1.shape.params() == pytest.approx(s0.shape.params(), rel=1e-12)
        assert_close(s1.position_m, s0.position_m, 1e-12, atol=1e-15, what=s0.name)
    q = original.neutral_configuration()
    for frame in original.frame_names:
        assert_close(dyn.frame_pose(back, q, frame), dyn.frame_pose(original, q, frame), 1e-12, atol=1e-15,
                     what=f"pose of {frame}")


def test_a_vehicle_toml_reads_back_bit_for_bit(aiauv, tmp_path):
    """Everything but the drag coefficients, which are divided back out of the gains, keeps its bits."""
    path = tmp_path / "aiauv.toml"
    path.write_text(to_toml(aiauv.with_options(quadratic_drag=True)))
    back = load_vehicle(path, quadratic_drag=True)
    a, b = aiauv.with_options(quadratic_drag=True).arrays[0], back.arrays[0]
    exact = np.r_[0:K.STRIP_DRAG + 1, K.RESTORING:K.BODY_WIDTH]
    np.testing.assert_array_equal(b[:, exact], a[:, exact])
    np.testing.assert_allclose(b, a, rtol=1e-14, atol=0)


# --- Pinocchio on the exported URDF --------------------------------------------------------------------------------
pin = pytest.importorskip("pinocchio")


def _quaternion_xyzw(R):
    return pin.Quaternion(np.ascontiguousarray(R)).coeffs()  # (x, y, z, w)


class Twin:
    """Pinocchio's model of an exported URDF (thrusters fixed: they are not degrees of freedom) and the maps
    between uvms's configurations and velocities and Pinocchio's."""

    def __init__(self, model, hydro):
        text = to_urdf(model, hydro).replace('type="continuous"', 'type="fixed"')
        self.pin = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
        self.data = self.pin.createData()
        self.model = model
        self.v_index = [self.pin.joints[self.pin.getJointId(j.name)].idx_v for j in model.description.joints]
        self.q_index = [self.pin.joints[self.pin.getJointId(j.name)].idx_q for j in model.description.joints]

    def configuration(self, q):
        out = np.zeros(self.pin.nq)
        out[:3] = F @ q[:3]
        R = dyn.frame_pose(self.model, q, "base")[:3, :3]
        out[3:7] = _quaternion_xyzw(F @ R @ F)
        out[self.q_index] = q[7:]
        return out

    def velocity_map(self):
        """T with ζ_pin = T ζ (base twist turned to FLU, joint rates moved to Pinocchio's order)."""
        n = self.model.nv
        T = np.zeros((n, n))
        T[:3, :3] = T[3:6, 3:6] = F
        for j, v in enumerate(self.v_index):
            T[v, 6 + j] = 1.0
        return T


@pytest.fixture(scope="module", params=PACKAGED_VEHICLES)
def packaged(request):
    return load_vehicle(request.param)


@pytest.mark.parametrize("hydro", DIALECTS)
def test_pinocchio_on_the_exported_urdf(packaged, hydro):
    twin = Twin(packaged, hydro)
    rigid = packaged.with_options(added_mass=False, damping=False, restoring=False)
    dry = VehicleModel(replace(packaged.description, links=tuple(
        replace(link, displaced_volume_m3=0.0) for link in packaged.description.links)), added_mass=False,
        damping=False)  # gravity alone: no buoyancy, which Pinocchio does not have
    assert (twin.pin.nq, twin.pin.nv) == (packaged.nq, packaged.nv)
    assert sum(i.mass for i in twin.pin.inertias) == pytest.approx(packaged.total_mass_kg(), rel=1e-12)
    T = twin.velocity_map()
    for q, _ in states(packaged, n=10):
        q_pin = twin.configuration(q)
        M_pin = pin.crba(twin.pin, twin.data, q_pin)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert_close(T.T @ M_pin @ T, dyn.mass_matrix(rigid, q), RTOL, what="M vs crba")
        g_pin = pin.computeGeneralizedGravity(twin.pin, twin.data, q_pin)
        assert_close(T.T @ g_pin, dyn.restoring_forces(dry, q), RTOL, atol=1e-9, what="gravity")
        pin.framesForwardKinematics(twin.pin, twin.data, q_pin)
        F4 = np.diag([1.0, -1.0, -1.0, 1.0])
        for frame in packaged.frame_names:
            urdf_name = {"base": packaged.link_names[0], "camera": CAMERA_LINK}.get(frame, frame)
            T_pin = twin.data.oMf[twin.pin.getFrameId(urdf_name)].homogeneous
            T_uvms = dyn.frame_pose(packaged, q, frame)
            expected = F4 @ T_uvms if frame == "camera" else F4 @ T_uvms @ F4  # the camera link is optical
            assert_close(T_pin, expected, RTOL, atol=1e-12, what=f"pose of {frame}")
