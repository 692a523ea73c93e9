"""Benchmark of one hierarchical-compliance controller step on the AIAUV (not a test; always exits 0).

The hierarchy is the paper's active mode: [SphereDistanceTask (1); CameraTask (6); JointTask minus one
joint (7)]; a second one has three hull set tasks active (issue 14): [HullDistanceTask (1) × 3; CameraTask (6);
JointTask minus three joints (5)], each a sphere 0.1 m beside a random link. "uvms" is ``HierarchicalComplianceController.compute``: the Cholesky + QR numerics of
docs/controller.md §2, J̄̇ and Ȧ (by default exactly, differentiated through the factorizations; the directional
central difference of §4a is timed too), the compact torque law of §3.
"uvms with the observer" is the same step with the momentum observer of τ_ext (``uvms.control.observer``):
p = Mζ and β = Cᵀζ − Dζ − g from the step's own model terms, the observer update, τ − τ_c (target ≤ 50 µs).
The baseline is a straightforward numpy implementation of the textbook projector formulas with explicit
inverses for the same step: M, C, D, g from ``uvms.dynamics``; J̄ and Γ at q and at q ⊕ ±hζ by
``textbook_extended_jacobian``; J̄̇ and Γ̇ by the same central difference; then ``textbook_torque``.
Both must give the same τ (checked to 1e-6 relative before timing). Figures are medians of single-call
times (µs), cycling through several random states.
The baselines of issue 16 are timed in the same run on the same hierarchies and states: TPIK
(``uvms.control.tpik.TaskPriorityIK.compute``: the kinematic layer, ζ̇_ref, one RNEA) and the OSF
(``uvms.control.osf.OperationalSpaceController.compute``), each checked against its numpy form first.

    /work/venv/bin/python bench/controller.py [--quick]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

try:
    from _common import median_call_us, run_main
except ImportError:  # imported as bench.controller
    from bench._common import median_call_us, run_main

TARGET_STEP_US = 50.0
TARGET_SPEEDUP = 10.0
N_STATES = 8


def block_diag(blocks) -> np.ndarray:
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    k = 0
    for b in blocks:
        out[k:k + b.shape[0], k:k + b.shape[0]] = b
        k += b.shape[0]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a rough figure in seconds)")
    args = parser.parse_args(argv)
    calls, baseline_calls = (400, 60) if args.quick else (5000, 600)

    t0 = time.perf_counter()
    from uvms import dynamics as dyn
    from uvms import load_vehicle
    from uvms.control import (
        CameraTask,
        HierarchicalComplianceController,
        JointTask,
        Level,
        SphereDistanceTask,
        TaskReference,
    )
    from uvms.control.hierarchy import (
        compact_torque_kernel,
        decompose,
        decompose_kernel,
        extended_jacobian_kernel,
        textbook_extended_jacobian,
        textbook_torque,
    )
    from uvms.control.observer import DisturbanceObserver
    from uvms.control.osf import OperationalSpaceController, OSFLevel
    from uvms.control.tpik import TaskPriorityIK, TPIKLevel
    from uvms.dynamics.integrator import integrate_configuration
    from uvms.spatial import rotation_about_axis, transform
    t_import = time.perf_counter() - t0

    model = load_vehicle("aiauv")  # controller model: added mass, linear damping, restoring
    rng = np.random.default_rng(0)

    def make_case():
        """A random state with its 3-level hierarchy (best-conditioned dropped joint) and references."""
        q = np.empty(model.nq)
        q[0:3] = rng.uniform(-5, 5, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(-1, 1, model.n_joints)
        zeta = rng.normal(0, 0.5, model.nv)
        direction = rng.normal(size=3)
        obstacle = SphereDistanceTask(center_m=tuple(q[0:3] + 1.5 * direction / np.linalg.norm(direction)),
                                      radius_m=0.3)
        camera, joints = CameraTask(), JointTask()
        M = dyn.mass_matrix(model, q)
        above = [obstacle.jacobian(model, q), camera.jacobian(model, q)]
        sigma = [decompose(M, above + [joints.without(k).jacobian(model, q)]).sigma_min.min()
                 for k in range(model.n_joints)]
        tasks = [obstacle, camera, joints.without(int(np.argmax(sigma)))]
        K_blocks = [np.array([[100.0]]), np.diag([200.0] * 3 + [20.0] * 3), 10.0 * np.eye(7)]
        D_blocks = [np.array([[150.0]]), np.diag([200.0] * 3 + [8.0] * 3), 20.0 * np.eye(7)]
        levels = [Level(t, K, D) for t, K, D in zip(tasks, K_blocks, D_blocks)]
        ctl = HierarchicalComplianceController(model, levels)
        T_cam = dyn.frame_pose(model, q, "camera")
        refs = {
            "obstacle": TaskReference(position=obstacle.value(model, q) + 0.05, velocity=np.zeros(1),
                                      acceleration=np.zeros(1)),
            "camera": TaskReference(position=T_cam @ transform(rotation_about_axis(np.array([0.0, 0.0, 1.0]),
                                                                                   0.05), [0.03, 0.0, 0.04]),
                                    velocity=rng.normal(0, 0.1, 6), acceleration=rng.normal(0, 0.1, 6)),
            "joints": TaskReference(position=tasks[2].value(model, q), velocity=np.zeros(7),
                                    acceleration=np.zeros(7)),
        }
        tpik = [TaskPriorityIK(model, [TPIKLevel(t, g) for t, g in zip(tasks, (0.4, 1.0, 0.8))], velocity_gain=6.0,
                               use_compiled=flag) for flag in (True, False)]
        osf = [OperationalSpaceController(model, [OSFLevel(t, K, D, np.diag(M_task)) for t, K, D, M_task in
                                                 zip(tasks, K_blocks, D_blocks, nominal_inertias(M, tasks, q))],
                                          use_compiled=flag) for flag in (True, False)]
        ctl_reference = HierarchicalComplianceController(model, levels, use_compiled=False)
        ctl_difference = HierarchicalComplianceController(model, levels, jbar_dot="difference")
        ctl_observer = HierarchicalComplianceController(model, levels,
                                                        observer=DisturbanceObserver(model.nv, 5.0, 0.01))
        return dict(q=q, zeta=zeta, tasks=tasks, ctl=ctl, ctl_reference=ctl_reference, ctl_difference=ctl_difference,
                    ctl_observer=ctl_observer, refs=refs, tpik=tpik, osf=osf,
                    K_blocks=K_blocks, D_blocks=D_blocks, min_sigma=max(sigma))

    def nominal_inertias(M, tasks, q):
        """The diagonal of each level's Λ_i at q (a desired inertia for the OSF)."""
        dec = decompose(M, [t.jacobian(model, q) for t in tasks])
        return [np.diag(L) for L in dec.Lambdas]

    cases = [make_case() for _ in range(N_STATES)]

    def textbook_step(case):
        """The same controller step from the textbook formulas with explicit inverses (numpy)."""
        q, zeta, tasks, refs = case["q"], case["zeta"], case["tasks"], case["refs"]
        M, C, D, g = dyn.dynamics_terms(model, q, zeta)
        jacobians = [t.jacobian(model, q) for t in tasks]
        h = case["ctl"].fd_step / np.linalg.norm(zeta)
        shifted = []
        for sign in (1.0, -1.0):
            qs = integrate_configuration(q, sign * h * zeta)
            Jbar_s, _, gammas_s = textbook_extended_jacobian(dyn.mass_matrix(model, qs),
                                                             [t.jacobian(model, qs) for t in tasks])
            shifted.append((Jbar_s, gammas_s))
        (Jp, Gp), (Jm, Gm) = shifted
        Jbar_dot = (Jp - Jm) / (2 * h)
        Gamma_dots = [(a - b) / (2 * h) for a, b in zip(Gp, Gm)]
        xd = np.concatenate([refs[t.name].velocity for t in tasks])
        xdd = np.concatenate([refs[t.name].acceleration for t in tasks])
        x_err = np.concatenate([t.error(model, q, refs[t.name]) for t in tasks])
        return textbook_torque(M, C, D, g, zeta, jacobians, Jbar_dot, Gamma_dots, xd, xdd, x_err,
                               case["K_blocks"], case["D_blocks"])

    def uvms_step(case):
        return case["ctl"].compute(0.0, case["q"], case["zeta"], case["refs"]).tau

    def observer_step(case):
        return case["ctl_observer"].compute(0.0, case["q"], case["zeta"], case["refs"]).tau

    def difference_step(case):
        return case["ctl_difference"].compute(0.0, case["q"], case["zeta"], case["refs"]).tau

    def reference_step(case):
        return case["ctl_reference"].compute(0.0, case["q"], case["zeta"], case["refs"]).tau

    def baseline_step(name, index=0):
        return lambda case: case[name][index].compute(0.0, case["q"], case["zeta"], case["refs"]).tau

    # JIT warm-up (compile, or load numba's cache) and the agreement check
    t = time.perf_counter()
    uvms_step(cases[0])
    t_warm = time.perf_counter() - t
    worst = 0.0
    for case in cases:
        tau, tau_ref = uvms_step(case), textbook_step(case)
        worst = max(worst, float(np.linalg.norm(tau - tau_ref) / np.linalg.norm(tau_ref)))
    assert worst <= 1e-6, f"compact and textbook τ disagree: relative difference {worst:.2e}"
    baseline_worst = {}
    for name in ("tpik", "osf"):
        baseline_step(name)(cases[0])
        baseline_worst[name] = max(float(np.linalg.norm(baseline_step(name)(c) - baseline_step(name, 1)(c))
                                         / np.linalg.norm(baseline_step(name, 1)(c))) for c in cases)
        assert baseline_worst[name] <= 1e-6, f"{name}: compiled and numpy τ disagree ({baseline_worst[name]:.1e})"

    # pieces of ctl.compute, each on its own precomputed inputs
    pieces_args = []
    for case in cases:
        ctl, q, zeta = case["ctl"], case["q"], case["zeta"]
        M, C, D, g = dyn.dynamics_terms(model, q, zeta)
        A = ctl.stacked_jacobian(q)
        Jbar, Lam, Jbar_inv, T, A_inv, _ = decompose_kernel(M, A, ctl.offsets)
        Jbar_dot, A_dot = ctl.derivatives(q, zeta)
        xd = np.concatenate([case["refs"][t.name].velocity for t in case["tasks"]])
        xdd = np.concatenate([case["refs"][t.name].acceleration for t in case["tasks"]])
        x_err = np.concatenate([t.error(model, q, case["refs"][t.name]) for t in case["tasks"]])
        kernel_args = (C + D, g, zeta, A, A_dot, Jbar, Jbar_dot, Jbar_inv, Lam, T, A_inv, ctl.offsets, xd,
                       xdd, x_err, block_diag(case["K_blocks"]), block_diag(case["D_blocks"]))
        pieces_args.append(dict(ctl=ctl, q=q, zeta=zeta, M=M, A=A, tasks=case["tasks"], refs=case["refs"],
                                kernel=kernel_args))
    pieces = [
        ("dynamics_terms (M, C, D, g)", lambda p: dyn.dynamics_terms(model, p["q"], p["zeta"])),
        ("stacked_jacobian (A)", lambda p: p["ctl"].stacked_jacobian(p["q"])),
        ("mass_matrix", lambda p: dyn.mass_matrix(model, p["q"])),
        ("decompose_kernel (§2)", lambda p: decompose_kernel(p["M"], p["A"], p["ctl"].offsets)),
        ("extended_jacobian_kernel", lambda p: extended_jacobian_kernel(p["M"], p["A"], p["ctl"].offsets)),
        ("compact_torque_kernel (§3)", lambda p: compact_torque_kernel(*p["kernel"])),
        ("ctl.derivatives (J̄̇, Ȧ; exact)", lambda p: p["ctl"].derivatives(p["q"], p["zeta"])),
        ("ctl.derivatives (J̄̇, Ȧ; §4a difference)", lambda p: p["ctl"].derivatives(p["q"], p["zeta"], "difference")),
        ("task errors (x̃ of the 3 levels)",
         lambda p: [t.error(model, p["q"], p["refs"][t.name]) for t in p["tasks"]]),
    ]
    piece_times = [(name, median_call_us(fn, [(p,) for p in pieces_args], calls)) for name, fn in pieces]

    # three hull set tasks active: [hull (1) × 3; camera (6); joints minus three (5)], spheres beside random links
    from uvms.control.tasks.hull import HullDistanceTask
    from uvms.model.shapes import PlacedShape, Sphere

    def make_hull_case():
        q = model.neutral_configuration()
        q[0:3] = rng.uniform(-1, 1, 3)
        q[7:] = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0]) + rng.uniform(-0.3, 0.3, model.n_joints)
        zeta = rng.normal(0, 0.2, model.nv)
        T = dyn.link_poses(model, q)
        shapes = model.description.shapes
        tasks = []
        for k, link in enumerate(rng.choice(len(shapes), 3, replace=False)):
            sh = shapes[link]
            R, p = T[sh.link, :3, :3], T[sh.link, :3, 3]
            axis = R @ sh.rotation[:, 0]
            g = rng.normal(size=3)
            g -= (g @ axis) * axis
            centre = R @ sh.position_m + p + (sh.shape.radius_m + 0.3 + 0.1) * g / np.linalg.norm(g)
            tasks.append(HullDistanceTask.of(model, PlacedShape(f"rock{k}", Sphere(0.3), None, np.eye(3), centre)))
        camera, joints = CameraTask(), JointTask()
        M = dyn.mass_matrix(model, q)
        for i in range(3):
            above = [t.jacobian(model, q) for t in tasks[:i + 1]] + [camera.jacobian(model, q)]
            sig = {k: decompose(M, above + [joints.without(k).jacobian(model, q)]).sigma_min.min()
                   for k in joints.joints}
            joints = joints.without(max(sig, key=sig.get))
        levels = [Level(t, 200.0, 400.0) for t in tasks] + [Level(camera, 0.0, 300.0), Level(joints, 20.0, 15.0)]
        refs = {t.name: TaskReference(position=t.value(model, q) + 0.05, velocity=np.zeros(1),
                                      acceleration=np.zeros(1)) for t in tasks}
        refs["camera"] = TaskReference(velocity=rng.normal(0, 0.1, 6), acceleration=rng.normal(0, 0.1, 6))
        refs["joints"] = TaskReference(position=joints.value(model, q), velocity=np.zeros(5), acceleration=np.zeros(5))
        return dict(q=q, zeta=zeta, ctl=HierarchicalComplianceController(model, levels), refs=refs)

    hull_cases = [make_hull_case() for _ in range(N_STATES)]
    uvms_step(hull_cases[0])  # (compile or load the hull kernels)
    t_hull = median_call_us(uvms_step, [(c,) for c in hull_cases], calls)
    t_uvms = median_call_us(uvms_step, [(c,) for c in cases], calls)
    t_observer = median_call_us(observer_step, [(c,) for c in cases], calls)
    t_difference = median_call_us(difference_step, [(c,) for c in cases], calls)
    t_reference = median_call_us(reference_step, [(c,) for c in cases], calls)
    t_numpy = median_call_us(textbook_step, [(c,) for c in cases], baseline_calls)
    t_tpik = median_call_us(baseline_step("tpik"), [(c,) for c in cases], calls)
    t_osf = median_call_us(baseline_step("osf"), [(c,) for c in cases], calls)
    speedup = t_numpy / t_uvms

    def verdict(ok):
        return "met" if ok else "MISSED"

    mode = "quick" if args.quick else "full"
    print(f"# uvms controller step benchmark ({mode}: medians of {calls} single calls, baseline "
          f"{baseline_calls}; {N_STATES} random states)")
    print()
    print(f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()} "
          f"({platform.processor() or 'cpu'}). Model: {model!r}.")
    print("Hierarchy: [obstacle distance (1); camera (6); joints minus one (7)], best-conditioned dropped "
          f"joint (min σ_min over the states {min(c['min_sigma'] for c in cases):.3f}).")
    print(f"Agreement of the two τ before timing: max relative difference {worst:.1e} (required ≤ 1e-6); the "
          f"baselines' compiled against numpy: TPIK {baseline_worst['tpik']:.1e}, OSF {baseline_worst['osf']:.1e}.")
    print()
    print("| step | median [µs] | target |")
    print("|---|---:|---|")
    step_ok, speedup_ok = verdict(t_uvms <= TARGET_STEP_US), verdict(speedup >= TARGET_SPEEDUP)
    print(f"| uvms `ctl.compute` (incl. J̄̇) | {t_uvms:.1f} | ≤ {TARGET_STEP_US:g} µs ({step_ok}) |")
    observer_ok = verdict(t_observer <= TARGET_STEP_US)
    print(f"| uvms `ctl.compute` with the momentum observer (update, τ − τ_c) | {t_observer:.1f} "
          f"(+{t_observer - t_uvms:.1f}) | ≤ {TARGET_STEP_US:g} µs ({observer_ok}) |")
    hull_ok = verdict(t_hull <= TARGET_STEP_US)
    print(f"| uvms `ctl.compute`, 3 hull set tasks active [hull ×3; camera; joints − 3] | {t_hull:.1f} "
          f"({t_hull / t_uvms:.2f}× the above) | ≤ {TARGET_STEP_US:g} µs ({hull_ok}) |")
    print(f"| uvms `ctl.compute` with `jbar_dot=\"difference\"` (§4a) | {t_difference:.1f} | |")
    print(f"| uvms reference path (`use_compiled=False`: one kernel per piece) | {t_reference:.1f} | |")
    print(f"| numpy textbook projectors, explicit inverses | {t_numpy:.1f} | |")
    print(f"| ratio numpy / uvms | {speedup:.1f}× | ≥ {TARGET_SPEEDUP:g}× ({speedup_ok}) |")
    for label, t_b in (("TPIK `TaskPriorityIK.compute` (kinematic layer, ζ̇_ref, RNEA)", t_tpik),
                       ("OSF `OperationalSpaceController.compute` (exact J̄̇)", t_osf)):
        print(f"| baseline: {label} | {t_b:.1f} ({t_b / t_uvms:.2f}× the compliance step) | ≤ {TARGET_STEP_US:g} µs "
              f"({verdict(t_b <= TARGET_STEP_US)}) |")
    print()
    print("Pieces of the reference path, each timed alone on precomputed inputs (the compiled path runs the same")
    print("algorithm in one kernel, sharing one kinematic pass between the model terms and the task Jacobians):")
    print()
    print("| piece | median [µs] |")
    print("|---|---:|")
    for name, t_piece in piece_times:
        print(f"| {name} | {t_piece:.1f} |")
    print()
    print("The §4a difference contains 2 × (mass_matrix + stacked_jacobian + extended_jacobian_kernel + "
          "integrate_configuration);")
    print("the exact derivative one kinematic pass (M, C, D, A, Ȧ) and the factor derivatives.")
    print(f"Import: {t_import:.2f} s; first ctl.compute (JIT compile or cache load): {t_warm:.2f} s.")
    return 0


if __name__ == "__main__":
    run_main(main)
