"""The hull's distance to a body as a set task (HullDistanceTask, docs/controller.md §12; docs/geometry.md §1–2).

σ is the smooth minimum (log-sum-exp, 1/κ = softness) of the signed distances of the vehicle's capsules to one
body, or against a plane of the capsules' end spheres. Checked: σ, J and J̇ζ and the J̇ row against finite
differences (smooth and exact minimum, a sphere and the seabed); the smooth minimum's bounds; across a change of
the closest link, J is continuous with the smooth minimum and jumps with the exact one; the compiled step of a
hierarchy with hull levels equals the reference path; strict priority with one, two and three hull tasks on top;
and μ = Λ̇/2 for a hull task at the top (the "energy" bound of eq. 25 rests on it).
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_close, fd_along, nonsingular_dropped_joint
from uvms import dynamics as dyn
from uvms.control import CameraTask, HierarchicalComplianceController, JointTask, Level, TaskReference, decompose
from uvms.control.tasks.hull import HullDistanceTask, probe_shapes
from uvms.dynamics.integrator import integrate_configuration
from uvms.geometry import DistanceQuery
from uvms.model.shapes import PlacedShape, Sphere, seabed
from uvms.spatial import rpy_to_quat

THETA_C = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0])


def state(model, rng, spread=0.3, speed=0.2):
    q = model.neutral_configuration()
    q[0:3] = rng.uniform(-1.0, 1.0, 3)
    q[3:7] = rpy_to_quat(*rng.uniform(-0.2, 0.2, 2), rng.uniform(-np.pi, np.pi))
    q[7:] = THETA_C + rng.uniform(-spread, spread, model.n_joints)
    return q, rng.normal(0.0, speed, model.nv)


def near_sphere(model, q, rng, radius=0.3, gap=0.15):
    """A sphere ``gap`` from a random point of a random link's axis, to the side of it."""
    T = dyn.link_poses(model, q)
    shapes = model.description.shapes
    s = shapes[rng.integers(len(shapes))]
    R, p = T[s.link, :3, :3], T[s.link, :3, 3]
    axis = R @ s.rotation[:, 0]
    point = R @ s.position_m + p + rng.uniform(-1.0, 1.0) * s.shape.half_length_m * axis
    g = rng.normal(size=3)
    g -= (g @ axis) * axis
    return PlacedShape("rock", Sphere(radius), None, np.eye(3), point + (s.shape.radius_m + radius + gap) * g /
                       np.linalg.norm(g))


@pytest.fixture(scope="module")
def cases(aiauv):
    rng = np.random.default_rng(14)
    out = []
    for k in range(6):
        q, zeta = state(aiauv, rng)
        body = near_sphere(aiauv, q, rng) if k % 2 == 0 else seabed(float(q[2]) + rng.uniform(0.3, 0.8))
        out.append((q, zeta, body))
    return out


@pytest.mark.parametrize("softness", [0.02, 0.0])
def test_value_jacobian_and_jdot_against_finite_differences(aiauv, cases, softness):
    for q, zeta, body in cases:
        task = HullDistanceTask.of(aiauv, body, softness_m=softness)
        x, J, jdz = task.kinematics(aiauv, q, zeta)
        rate = fd_along(lambda qs: task.value(aiauv, qs), q, zeta, 1e-6)
        row_fd = fd_along(lambda qs: task.jacobian(aiauv, qs), q, zeta, 1e-6)
        row = task.jacobian_rate(aiauv, q, zeta)
        where = f"{body.name}, softness {softness}"
        assert float((J @ zeta)[0]) == pytest.approx(float(rate[0]), rel=1e-6, abs=1e-9), where + ": J ζ"
        assert_close(row, row_fd, 1e-5, atol=1e-8, what=where + ": J̇ row")
        assert float((row @ zeta)[0]) == pytest.approx(float(jdz[0]), rel=1e-9, abs=1e-12), where + ": J̇ row · ζ"


def test_smooth_minimum_is_conservative_and_tight(aiauv, cases):
    """min − s log N ≤ σ ≤ min over the pairs (N probes), and softness 0 is the exact minimum."""
    for q, _, body in cases:
        exact = HullDistanceTask.of(aiauv, body, softness_m=0.0).value(aiauv, q)[0]
        pairs = DistanceQuery(aiauv, probe_shapes(aiauv.description.shapes, body), [body])(q).distance_m
        assert exact == pytest.approx(float(pairs.min()), abs=1e-12)
        for s in (0.005, 0.02, 0.1):
            smooth = HullDistanceTask.of(aiauv, body, softness_m=s).value(aiauv, q)[0]
            assert exact - s * np.log(pairs.size) - 1e-12 <= smooth <= exact + 1e-12


@pytest.mark.parametrize("softness", [0.02, 0.0])
def test_the_pairs_left_out_change_nothing(aiauv, cases, softness):
    """The kernel computes only the pairs within NEGLIGIBLE softnesses of the nearest's upper bound: σ, J, J̇ζ and
    the J̇ row are those of the smooth minimum over every pair (to the last bits), and far links are left out."""
    from uvms.control.tasks.hull import hull_distance_kernel, smooth_minimum
    from uvms.geometry.distance import PAIR_JACOBIAN, pair_distances_and_rates, pair_workspace

    body_rows, _, ints, _ = aiauv.arrays
    left_out = 0
    for q, zeta, body in cases:
        task = HullDistanceTask.of(aiauv, body, softness_m=softness)
        vehicle, environment = task._vehicle, task._environment
        shape = (vehicle.shape[0], 1)
        results = []
        for cut in (True, False):
            pairs = np.empty(shape + (PAIR_JACOBIAN + aiauv.nv,))
            rows = np.empty(shape + (aiauv.nv,))
            J, J_dot = np.empty(aiauv.nv), np.empty(aiauv.nv)
            ws = pair_workspace(aiauv.n_bodies)
            if cut:
                sigma, jdz, _ = hull_distance_kernel(body_rows, ints, vehicle, environment, softness, q, zeta, pairs,
                                                     ws, J, rows, J_dot)
                left_out += int(np.isinf(pairs[:, 0, 0]).sum())
            else:
                pair_distances_and_rates(body_rows, ints, vehicle, environment, q, zeta, np.inf, pairs, ws, rows)
                sigma, jdz, _ = smooth_minimum(pairs, rows, zeta, softness, J, J_dot)
            results.append((sigma, jdz, J, J_dot))
        for got, every in zip(*results, strict=True):
            np.testing.assert_allclose(got, every, rtol=1e-14, atol=1e-15, err_msg=f"{body.name}, s = {softness}")
    assert left_out > 0


def test_plane_probes_are_the_capsules_end_spheres(aiauv):
    """Against a plane each capsule is its two end spheres; their minimum is the capsule's exact distance."""
    floor = seabed(1.0)
    probes = probe_shapes(aiauv.description.shapes, floor)
    assert len(probes) == 2 * len(aiauv.description.shapes)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, _ = state(aiauv, rng, spread=0.8)
        hull = DistanceQuery(aiauv, aiauv.description.shapes, [floor])(q).distance_m.min()
        ends = DistanceQuery(aiauv, probes, [floor])(q).distance_m.min()
        assert ends == pytest.approx(hull, abs=1e-12)


def closest_link_switches(model, exact, q, zeta, span=1.0, samples=400):
    """[(t_before, t_after)] bracketing, to 1e-12 s, every instant along q ⊕ tζ (|t| ≤ span, at the sampling's
    resolution) where the closest vehicle shape changes."""
    def closest(t):
        return exact.closest_shape(model, integrate_configuration(q, t * zeta))

    ts = np.linspace(-span, span, samples)
    names = [closest(t) for t in ts]
    out = []
    for k in range(samples - 1):
        if names[k] == names[k + 1]:
            continue
        lo, hi = ts[k], ts[k + 1]
        while hi - lo > 1e-12:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if closest(mid) == names[k] else (lo, mid)
        out.append((lo, hi))
    return out


def test_across_a_closest_link_switch_the_smooth_jacobian_is_continuous(aiauv):
    """A sphere inside the C, the base sliding across it so that the closest link changes several times: where
    two neighbours meet at their shared joint sphere even the exact minimum's J is continuous, but where the
    closest point jumps between links that are not neighbours it jumps by O(1); the smooth minimum's J changes
    by less than 1e-8 across every switch (bracketed to 1e-12 s)."""
    q = aiauv.neutral_configuration()
    q[7:] = THETA_C
    T = dyn.link_poses(aiauv, q)
    centre = np.mean([T[i, :3, 3] for i in range(aiauv.n_bodies)], axis=0)  # inside the C
    body = PlacedShape("rock", Sphere(0.15), None, np.eye(3), centre)
    zeta = np.zeros(aiauv.nv)
    zeta[0:3] = T[0, :3, :3].T @ np.array([0.0, 0.9, 0.0])
    exact = HullDistanceTask.of(aiauv, body, softness_m=0.0)
    smooth = HullDistanceTask.of(aiauv, body, softness_m=0.02)
    switches = closest_link_switches(aiauv, exact, q, zeta)
    assert len(switches) >= 2
    jumps = []
    for lo, hi in switches:
        before, after = (integrate_configuration(q, t * zeta) for t in (lo, hi))
        jumps.append((np.linalg.norm(exact.jacobian(aiauv, after) - exact.jacobian(aiauv, before)),
                      np.linalg.norm(smooth.jacobian(aiauv, after) - smooth.jacobian(aiauv, before))))
    assert max(j for j, _ in jumps) > 0.05, f"some switch should make the exact minimum's J jump: {jumps}"
    assert max(s for _, s in jumps) < 1e-8, f"the smooth minimum's J jumped: {jumps}"


def hull_hierarchy(model, q, bodies, rng):
    tasks = [HullDistanceTask.of(model, body) for body in bodies]
    camera = CameraTask()
    joints = JointTask()
    for i in range(len(tasks)):  # one joint per hull task, each keeping the hierarchy so far well conditioned
        joints = joints.without(nonsingular_dropped_joint(model, q, tasks[:i + 1] + [camera], joints))
    levels = [Level(t, 200.0, 400.0) for t in tasks] + [Level(camera, 0.0, 300.0), Level(joints, 20.0, 15.0)]
    refs = {t.name: TaskReference(position=t.value(model, q) + 0.05, velocity=np.zeros(1), acceleration=np.zeros(1))
            for t in tasks}
    refs["camera"] = TaskReference(velocity=rng.normal(0.0, 0.05, 6), acceleration=rng.normal(0.0, 0.05, 6))
    refs["joints"] = TaskReference(position=joints.value(model, q), velocity=np.zeros(joints.dim),
                                   acceleration=np.zeros(joints.dim))
    return tasks + [camera, joints], levels, refs


def spheres_around(model, q, rng, n):
    bodies = []
    for k in range(n):
        body = near_sphere(model, q, rng, gap=0.1 + 0.05 * k)
        bodies.append(PlacedShape(f"rock{k}", body.shape, None, np.eye(3), body.position_m))
    return bodies


@pytest.mark.parametrize("n_hull", [1, 2, 3])
def test_compiled_step_equals_the_reference_path_with_hull_levels(aiauv, n_hull):
    rng = np.random.default_rng(20 + n_hull)
    q, zeta = state(aiauv, rng)
    _, levels, refs = hull_hierarchy(aiauv, q, spheres_around(aiauv, q, rng, n_hull), rng)
    compiled = HierarchicalComplianceController(aiauv, levels)
    reference = HierarchicalComplianceController(aiauv, levels, use_compiled=False)
    assert compiled.compiled and compiled.jbar_dot_method == "exact" and not reference.compiled
    a, b = compiled.compute(0.0, q, zeta, refs), reference.compute(0.0, q, zeta, refs)
    assert_close(a.task_error, b.task_error, 1e-12, what="x̃")
    assert_close(a.tau - dyn.restoring_forces(aiauv, q), b.tau - dyn.restoring_forces(aiauv, q), 1e-6,
                 what="τ (exact J̄̇ vs the §4a difference)")


@pytest.mark.parametrize("n_hull", [1, 2, 3])
def test_strict_priority_with_hull_tasks_on_top(aiauv, n_hull):
    """A force J̄_jᵀδF on level j changes no acceleration of a level above it (1e-9), with 1-3 hull levels."""
    rng = np.random.default_rng(40 + n_hull)
    q, zeta = state(aiauv, rng)
    tasks, levels, refs = hull_hierarchy(aiauv, q, spheres_around(aiauv, q, rng, n_hull), rng)
    ctl = HierarchicalComplianceController(aiauv, levels)
    tau = ctl.compute(0.0, q, zeta, refs).tau
    dec = decompose(dyn.mass_matrix(aiauv, q), [t.jacobian(aiauv, q) for t in tasks])

    def accelerations(t):
        zdd = dyn.forward_dynamics(aiauv, q, zeta, t)
        return np.concatenate([t_.jacobian(aiauv, q) @ zdd + t_.jdot_zeta(aiauv, q, zeta) for t_ in tasks])

    base = accelerations(tau)
    offsets = dec.offsets
    for j in range(len(tasks)):
        sj = slice(int(offsets[j]), int(offsets[j + 1]))
        u = rng.normal(size=tasks[j].dim)
        change = accelerations(tau + dec.Jbar[sj].T @ (dec.Lambdas[j] @ u)) - base
        for i in range(j):
            si = slice(int(offsets[i]), int(offsets[i + 1]))
            assert np.linalg.norm(change[si]) <= 1e-9 * (np.linalg.norm(base) + 1.0), (
                f"level {j + 1} moved level {i + 1} by {np.linalg.norm(change[si]):.2e}")
        assert_close(change[sj], u, 1e-7, what=f"level {j + 1}")


def test_top_level_mu_of_a_hull_task_is_half_the_rate_of_its_inertia(aiauv, cases):
    """μ_11 = Z_1ᵀCZ_1 − Λ_1J̇_1Z_1 = Λ̇_1/2 (Λ̇ − 2μ skew, a scalar here): μ does no work in ½Λσ̇² + ½Kx̃²,
    which is what the "energy" bound of eq. 25 uses (uvms.analysis.safezone)."""
    from uvms.analysis.safezone import top_level_dynamics

    for q, zeta, body in cases:
        task = HullDistanceTask.of(aiauv, body)
        M, C, D, _ = dyn.dynamics_terms(aiauv, q, zeta)
        lam, damp, delta = top_level_dynamics(M, C, D, task.jacobian(aiauv, q)[0],
                                              task.jacobian_rate(aiauv, q, zeta)[0])

        def inertia(qs):
            J = task.jacobian(aiauv, qs)[0]
            return np.array([1.0 / (J @ np.linalg.solve(dyn.mass_matrix(aiauv, qs), J))])

        lam_dot = float(fd_along(inertia, q, zeta, 1e-6)[0])
        assert damp - delta == pytest.approx(0.5 * lam_dot, rel=1e-5, abs=1e-6 * lam)
