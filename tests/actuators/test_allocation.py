"""The actuator layer: the thruster matrix B(q) against independently computed generalized forces, the
weighted pseudo-inverse allocation, saturation ("clip" and "scale", per direction for thrusters whose reverse
limit differs from the forward one) and the first-order thruster lag.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import assert_close, fd_body_twist, random_state

from uvms import dynamics as dyn
from uvms import load_vehicle
from uvms.actuators import FirstOrderLag, ThrusterAllocator, actuator_bounds, actuator_limits, actuator_matrix
from uvms.actuators.allocation import allocate_kernel
from uvms.errors import ConfigError

C_SHAPE_RAD = np.array([np.pi / 4, 0.0] * 4)  # docs/vehicle-model.md row 17: four yaw joints at 45°


@pytest.fixture(scope="module")
def states(aiauv):
    rng = np.random.default_rng(77)
    return [random_state(aiauv, rng) for _ in range(8)]


def configuration(model, theta):
    q = model.neutral_configuration()
    q[7:] = theta
    return q


def thruster_generalized_force(model, q, thruster) -> np.ndarray:
    """J_bᵀ[d; r × d]: the generalized force of a unit thrust, from the link's body Jacobian."""
    wrench = np.concatenate([thruster.direction, np.cross(thruster.position_m, thruster.direction)])
    return dyn.frame_jacobian(model, q, model.link_names[thruster.link]).T @ wrench


def test_thruster_columns_are_the_generalized_forces_of_the_thrusters(aiauv, states):
    n_thr = aiauv.n_thrusters
    for q, _ in states + [(configuration(aiauv, C_SHAPE_RAD), None)]:
        B = actuator_matrix(aiauv, q)
        assert B.shape == (aiauv.nv, n_thr + aiauv.n_joints)
        for k, thruster in enumerate(aiauv.description.thrusters):
            assert_close(B[:, k], thruster_generalized_force(aiauv, q, thruster), 1e-12, what=thruster.name)
        assert_close(B[:, n_thr:], np.vstack([np.zeros((6, aiauv.n_joints)), np.eye(aiauv.n_joints)]), 0.0,
                     what="joint servo columns")


def test_thruster_columns_do_the_virtual_work_of_the_thrust(aiauv, states):
    """Independent of the Jacobian kernels: B[c, k] = power of a unit thrust at the thruster point for
    ζ = e_c, with the link twist from finite differences of the link pose."""
    q, _ = states[0]
    B = actuator_matrix(aiauv, q)
    for k, thruster in enumerate(aiauv.description.thrusters):
        link = aiauv.link_names[thruster.link]
        for c in range(aiauv.nv):
            twist = fd_body_twist(lambda qs: dyn.frame_pose(aiauv, qs, link), q, np.eye(aiauv.nv)[c])
            point_velocity = twist[0:3] + np.cross(twist[3:6], thruster.position_m)
            assert B[c, k] == pytest.approx(thruster.direction @ point_velocity, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("theta", [np.zeros(8), C_SHAPE_RAD], ids=["neutral", "C-shape"])
def test_actuator_matrix_has_full_row_rank(aiauv, theta):
    B = actuator_matrix(aiauv, configuration(aiauv, theta))
    sv = np.linalg.svd(B, compute_uv=False)
    assert sv.size == aiauv.nv
    assert sv.min() > 1e-3 * sv.max(), f"σ = {sv}"


def _weighted_pinv_allocation(model, q, tau):
    """u = W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹τ with W = diag(1/u_max²), written as u = S pinv(BS) τ with S = diag(u_max)."""
    S = np.diag(actuator_limits(model))
    return S @ np.linalg.pinv(actuator_matrix(model, q) @ S) @ tau


@pytest.mark.parametrize("mode", ["clip", "scale"])
def test_allocation_reproduces_tau_inside_the_limits(aiauv, states, mode):
    """A τ = Bu with every |u_i| ≤ 0.2 u_max: the weighted minimum-norm solution stays within the limits
    (‖u/u_max‖ ≤ 0.2√15 < 1), so τ is reproduced exactly and nothing saturates."""
    rng = np.random.default_rng(5)
    allocator = ThrusterAllocator(aiauv, saturation=mode)
    limits = actuator_limits(aiauv)
    for q, _ in states + [(configuration(aiauv, C_SHAPE_RAD), None)]:
        tau = actuator_matrix(aiauv, q) @ (0.2 * limits * rng.uniform(-1.0, 1.0, limits.size))
        alloc = allocator.allocate(q, tau)
        assert_close(alloc.tau_applied, tau, 1e-10, what="B u = τ")
        assert not alloc.any_saturated and not alloc.saturated.any()
        assert_close(alloc.u, alloc.u_requested, 0.0)
        assert alloc.residual < 1e-10
        assert np.all(np.abs(alloc.u) <= limits)
        assert_close(alloc.u_requested, _weighted_pinv_allocation(aiauv, q, tau), 1e-9, what="weighted pinv")


@pytest.mark.parametrize("mode", ["clip", "scale"])
def test_large_tau_saturates_exactly_the_actuators_over_their_limit(aiauv, states, mode):
    rng = np.random.default_rng(6)
    allocator = ThrusterAllocator(aiauv, saturation=mode)
    limits = actuator_limits(aiauv)
    for q, _ in states:
        tau = actuator_matrix(aiauv, q) @ (limits * rng.uniform(-1.5, 1.5, limits.size))
        alloc = allocator.allocate(q, tau)
        u_req = _weighted_pinv_allocation(aiauv, q, tau)
        assert_close(alloc.u_requested, u_req, 1e-9)
        over = np.abs(u_req) > limits
        assert 0 < over.sum() < limits.size, "the case must saturate some actuators and not others"
        assert np.array_equal(alloc.saturated, over)
        assert alloc.any_saturated
        assert np.all(np.abs(alloc.u) <= limits * (1.0 + 1e-12))
        assert_close(alloc.tau_applied, actuator_matrix(aiauv, q) @ alloc.u, 1e-12)
        if mode == "clip":
            assert_close(alloc.u[~over], u_req[~over], 1e-12, what="unsaturated actuators keep their request")
            assert_close(np.abs(alloc.u[over]), limits[over], 1e-12, what="saturated ones sit at the limit")
        else:
            s = (alloc.u @ u_req) / (u_req @ u_req)
            assert 0.0 < s < 1.0
            assert_close(alloc.u, s * u_req, 1e-12, what="u ∥ u_requested")
            assert np.max(np.abs(alloc.u) / limits) == pytest.approx(1.0, rel=1e-12)
            assert_close(alloc.tau_applied, s * tau, 1e-9, what="the generalized force keeps its direction")


def test_unknown_saturation_mode_is_rejected(aiauv):
    with pytest.raises(ConfigError) as info:
        ThrusterAllocator(aiauv, saturation="wrap")
    assert info.value.field == "actuators.saturation"


# --- limits per direction (a T200 pushes 51.4 N forward, 39.9 N in reverse) -------------------------------------
@pytest.fixture(scope="module")
def bluerov():
    return load_vehicle("bluerov2-heavy-alpha5")


def test_bounds_per_direction(aiauv, bluerov):
    np.testing.assert_array_equal(actuator_bounds(aiauv)[0], actuator_bounds(aiauv)[1])  # symmetric: one limit
    bounds = actuator_bounds(bluerov)
    np.testing.assert_array_equal(bounds[0, :8], np.full(8, 51.44))
    np.testing.assert_array_equal(bounds[1, :8], np.full(8, 39.90))
    np.testing.assert_array_equal(bounds[:, 8:], np.full((2, 4), 9.0))  # joint torques: symmetric
    np.testing.assert_array_equal(actuator_limits(bluerov)[:8], np.full(8, 39.90))  # the weights' scale


def test_kernel_clips_and_scales_each_actuator_to_the_bound_of_its_direction():
    """Two actuators that each move one coordinate: u_req = τ; bounds +5/−2 and +3/−4."""
    B = np.eye(2)
    bounds = np.array([[5.0, 3.0], [2.0, 4.0]])
    w_inv = np.ones(2)
    for tau, clipped in (((6.0, -5.0), (5.0, -4.0)), ((-3.0, 3.5), (-2.0, 3.0)), ((4.0, -3.0), (4.0, -3.0))):
        tau = np.array(tau)
        _, u, _, saturated, _ = allocate_kernel(B, tau, w_inv, bounds, False)
        np.testing.assert_array_equal(u, clipped)
        np.testing.assert_array_equal(saturated, np.asarray(clipped) != tau)
        _, u, _, _, _ = allocate_kernel(B, tau, w_inv, bounds, True)
        ratios = np.where(tau >= 0, tau / bounds[0], -tau / bounds[1])
        np.testing.assert_allclose(u, tau / max(1.0, ratios.max()), rtol=1e-15)
        assert np.all(u <= bounds[0]) and np.all(u >= -bounds[1])


@pytest.mark.parametrize("mode", ["clip", "scale"])
def test_heave_saturates_the_vertical_thrusters_per_direction(bluerov, mode):
    """A large downward and a large upward heave force: the four vertical thrusters (FRD +z) saturate at +51.44 N
    pushing down and at −39.90 N pushing up; the horizontal ones are not asked for anything."""
    allocator = ThrusterAllocator(bluerov, saturation=mode)
    q = bluerov.neutral_configuration()
    vertical = [k for k, t in enumerate(bluerov.description.thrusters) if t.direction[2] > 0.99]
    assert len(vertical) == 4
    for force, bound in ((400.0, 51.44), (-400.0, -39.90)):
        tau = np.zeros(bluerov.nv)
        tau[2] = force
        alloc = allocator.allocate(q, tau)
        np.testing.assert_allclose(alloc.u_requested[vertical], force / 4.0, rtol=1e-9)
        np.testing.assert_allclose(alloc.u[vertical], bound, rtol=1e-12)
        assert alloc.saturated[vertical].all() and alloc.saturated.sum() == 4
        assert alloc.tau_applied[2] == pytest.approx(4.0 * bound, rel=1e-9)


@pytest.mark.parametrize("mode", ["clip", "scale"])
def test_allocation_stays_within_the_bounds_of_each_direction(bluerov, mode):
    rng = np.random.default_rng(8)
    allocator = ThrusterAllocator(bluerov, saturation=mode)
    bounds = actuator_bounds(bluerov)
    forward_only = reverse_over = False  # asked for a thrust only the forward direction gives; past the reverse
    for _ in range(40):
        q, _ = random_state(bluerov, rng)
        tau = actuator_matrix(bluerov, q) @ (bounds[0] * rng.uniform(-2.0, 2.0, bounds.shape[1]))
        alloc = allocator.allocate(q, tau)
        u_req = alloc.u_requested
        over = np.where(u_req >= 0, u_req > bounds[0], -u_req > bounds[1])
        np.testing.assert_array_equal(alloc.saturated, over)
        assert np.all(alloc.u <= bounds[0] * (1 + 1e-12)) and np.all(alloc.u >= -bounds[1] * (1 + 1e-12))
        forward_only |= bool(np.any((u_req[:8] > 39.90) & (u_req[:8] <= 51.44)))
        reverse_over |= bool(np.any(u_req[:8] < -39.90))
        if mode == "clip":
            np.testing.assert_array_equal(alloc.u, np.clip(u_req, -bounds[1], bounds[0]))
    assert forward_only and reverse_over, "the cases must ask thrusts between the two limits"


# --- thruster lag -------------------------------------------------------------------------------------------
def test_first_order_lag_reaches_63_percent_after_one_time_constant():
    T = np.array([0.1, 0.15, 0.2, 0.0])
    command = np.array([10.0, -20.0, 5.0, 7.0])
    dt = 1e-3
    lag = FirstOrderLag(T)
    history = np.array([lag.step(command, dt) for _ in range(2000)])  # 2 s
    times = dt * np.arange(1, 2001)
    for k in range(3):
        at_T = history[round(T[k] / dt) - 1, k]
        assert at_T / command[k] == pytest.approx(1.0 - np.exp(-1.0), rel=1e-9)
        assert_close(history[:, k], command[k] * (1.0 - np.exp(-times / T[k])), 1e-9)
        assert abs(history[-1, k] - command[k]) <= np.exp(-9.0) * abs(command[k])  # converges
    assert np.all(history[:, 3] == command[3])  # T = 0: no lag


def test_first_order_lag_is_exact_for_a_held_command():
    """The discretization is exact under a zero-order hold: one step of 10 ms equals ten of 1 ms."""
    T = np.array([0.1, 0.3])
    coarse, fine = FirstOrderLag(T), FirstOrderLag(T)
    coarse.reset([1.0, -2.0])
    fine.reset([1.0, -2.0])
    command = np.array([4.0, 3.0])
    a = coarse.step(command, 0.01)
    for _ in range(10):
        b = fine.step(command, 0.001)
    assert_close(a, b, 1e-13)
    assert_close(a, command + (np.array([1.0, -2.0]) - command) * np.exp(-0.01 / T), 1e-13)


def test_a_vehicle_whose_thrusters_do_not_span_the_base_is_rejected(tmp_path):
    """Two thrusters cannot produce all 6 base wrenches: the allocation is undefined, and says why."""
    from uvms.model.loader import resolve_vehicle_path
    from uvms.model.vehicle import load_vehicle

    text = resolve_vehicle_path("aiauv").read_text()
    head, *blocks = text.split("[[thrusters]]")
    tail = blocks[-1][blocks[-1].find("\n["):] if "\n[" in blocks[-1] else ""
    path = tmp_path / "two_thrusters.toml"
    path.write_text("[[thrusters]]".join([head, *blocks[:2]]) + tail)
    model = load_vehicle(str(path))
    assert len(model.description.thrusters) == 2
    with pytest.raises(ConfigError) as info:
        ThrusterAllocator(model)
    assert info.value.field == "thrusters" and "span 2 of the 6 base directions" in str(info.value)
