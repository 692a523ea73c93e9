"""Benchmark of the cost growth with vehicle size: snakes of 3 to 20 main links (not a test; always exits 0).

The family is generated here as vehicle TOML files (in a temporary directory) with the structure of the AIAUV:
main links of 0.6 m (radius 0.09 m, centre of gravity 0.02 m below the axis) joined by 2-DOF joints, yaw (z)
then pitch (y) with a 0.1 m joint link between them, a camera at the tip of the last main link, no thrusters,
added mass, damping and restoring by strip theory. n main links give 2(n − 1) joints, 2n − 1 bodies and
nv = 2n + 4. Each is loaded with ``uvms.load_vehicle(path)``.

Timed per size (medians of single calls from Python, cycling through random states): ``forward_dynamics``
(ABA, expected O(n)), ``mass_matrix`` (CRBA, O(n²)), ``dynamics_terms`` (M, C, D, g: assembled from the body
Jacobians as Σᵢ Jᵢᵀ(·)Jᵢ, O(n³)), one ``rk4_step`` (four ABAs, O(n)), and one
controller step ``HierarchicalComplianceController.compute`` with [CameraTask (6, K = 0, D = 100); JointTask
over all joints (K = 10, D = 10)], J̄̇ included (its dense factorizations: O(n³) at large n). The exponent p
of time ∝ nv^p is the least-squares slope on log-log, over all sizes and over the larger half (where the fixed
cost of a Python call weighs less). numba compiles per type signature, not per size: one warm-up suffices.
All sizes are timed in turn, in several passes, and the samples of each pooled.

    /work/venv/bin/python bench/scaling.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

try:
    from _common import call_samples_us, environment, fit_exponent, fmt, print_table, run_main
except ImportError:  # imported as bench.scaling
    from bench._common import call_samples_us, environment, fit_exponent, fmt, print_table, run_main

SIZES = tuple(range(3, 21))  # main links
QUICK_SIZES = (3, 4, 5, 6, 8, 10, 12, 14, 17, 20)
MAIN_LENGTH_M, JOINT_LENGTH_M, RADIUS_M, COG_DROP_M = 0.6, 0.1, 0.09, 0.02
N_STATES = 8
DT = 1e-3


def snake_toml(n_links: int) -> str:
    """A vehicle file of ``n_links`` main links in the layout of the AIAUV (see the module docstring)."""
    lines = [
        f'name = "snake{n_links}"',
        f'description = "generated snake: {n_links} main links, {2 * (n_links - 1)} joints, no thrusters"',
        "fluid_density_kg_m3 = 1026.0",
        "gravity_m_s2 = 9.81",
        "drag_strips = 9",
        "",
        "[hydrodynamics]",
        "lateral_added_mass_coefficient = 1.0",
        "axial_added_mass_ratio = 0.2",
        "cross_flow_drag_coefficient = 0.5",
        "surge_drag_coefficient = 0.2",
        "roll_drag_coefficient = 0.1",
        "linear_damping_coefficient = 0.1",
    ]
    for i in range(1, n_links + 1):
        lines += ["", "[[links]]", f'name = "link{i}"', f"length_m = {MAIN_LENGTH_M}",
                  f"radius_m = {RADIUS_M}", f"cog_m = [{MAIN_LENGTH_M / 2}, 0.0, {COG_DROP_M}]"]
        if i < n_links:
            lines += ["", "[[links]]", f'name = "joint_link{i}"', f"length_m = {JOINT_LENGTH_M}",
                      f"radius_m = {RADIUS_M}"]
    for i in range(1, n_links):
        lines += ["", "[[joints]]", f'name = "joint{2 * i - 1}"', f'parent = "link{i}"',
                  f'child = "joint_link{i}"', "axis = [0.0, 0.0, 1.0]"]  # yaw
        lines += ["", "[[joints]]", f'name = "joint{2 * i}"', f'parent = "joint_link{i}"',
                  f'child = "link{i + 1}"', "axis = [0.0, 1.0, 0.0]"]  # pitch
    lines += ["", "[camera]", f'link = "link{n_links}"', f"position_m = [{MAIN_LENGTH_M}, 0.0, 0.0]",
              "rotation = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer sizes and repetitions (a rough figure)")
    args = parser.parse_args(argv)
    sizes = QUICK_SIZES if args.quick else SIZES
    calls, ctl_calls = (1000, 400) if args.quick else (4500, 1500)
    passes = 2 if args.quick else 3

    t0 = time.perf_counter()
    from uvms import dynamics as dyn
    from uvms import load_vehicle
    from uvms.control import CameraTask, HierarchicalComplianceController, JointTask, Level, TaskReference
    from uvms.dynamics.integrator import rk4_step

    t_import = time.perf_counter() - t0

    rng = np.random.default_rng(0)
    columns = ["forward_dynamics", "mass_matrix", "dynamics_terms", "rk4_step", "ctl.compute"]
    cases = []  # (n_links, n_joints, nv, states, {column: (fn, calls)})
    min_sigma = np.inf
    t_warm = None
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="uvms-scaling-") as tmp:
        for n_links in sizes:
            path = Path(tmp) / f"snake{n_links}.toml"
            path.write_text(snake_toml(n_links))
            model = load_vehicle(path)  # added mass, linear damping, restoring
            nj = model.n_joints
            assert nj == 2 * (n_links - 1) and model.nv == 2 * n_links + 4, "unexpected snake layout"
            levels = [Level(CameraTask(), stiffness=0.0, damping=100.0),
                      Level(JointTask(n_joints=nj), stiffness=10.0, damping=10.0)]
            ctl = HierarchicalComplianceController(model, levels)

            states = []
            for _ in range(N_STATES):
                q = np.empty(model.nq)
                q[0:3] = rng.uniform(-5, 5, 3)
                quat = rng.normal(size=4)
                q[3:7] = quat / np.linalg.norm(quat)
                q[7:] = rng.uniform(-0.6, 0.6, nj)  # inside the joint limits; any pose is regular here
                zeta = rng.normal(0, 0.3, model.nv)  # nonzero: J̄̇ by the central difference is computed
                tau = rng.normal(0, 10, model.nv)
                refs = {
                    "camera": TaskReference(velocity=rng.normal(0, 0.1, 6), acceleration=np.zeros(6)),
                    "joints": TaskReference(position=q[7:] + rng.normal(0, 0.05, nj), velocity=np.zeros(nj),
                                            acceleration=np.zeros(nj)),
                }
                states.append((q, zeta, tau, refs))

            if t_warm is None:  # JIT compile or cache load: once, for the first size
                t = time.perf_counter()
                q, zeta, tau, refs = states[0]
                dyn.forward_dynamics(model, q, zeta, tau)
                dyn.mass_matrix(model, q)
                dyn.dynamics_terms(model, q, zeta)
                rk4_step(model, q, zeta, tau, DT)
                ctl.compute(0.0, q, zeta, refs)
                t_warm = time.perf_counter() - t
            for q, zeta, tau, refs in states:  # regular hierarchy at every timed state
                out = ctl.compute(0.0, q, zeta, refs)
                assert np.all(np.isfinite(out.tau)), f"non-finite τ for {n_links} links"
                min_sigma = min(min_sigma, float(out.sigma_min.min()))

            calls_of = {
                "forward_dynamics": (lambda q, z, tau, r, m=model: dyn.forward_dynamics(m, q, z, tau), calls),
                "mass_matrix": (lambda q, z, tau, r, m=model: dyn.mass_matrix(m, q), calls),
                "dynamics_terms": (lambda q, z, tau, r, m=model: dyn.dynamics_terms(m, q, z), calls),
                "rk4_step": (lambda q, z, tau, r, m=model: rk4_step(m, q, z, tau, DT), calls),
                "ctl.compute": (lambda q, z, tau, r, c=ctl: c.compute(0.0, q, z, r), ctl_calls),
            }
            cases.append((n_links, nj, model.nv, states, calls_of))
        # all sizes timed in turn, `passes` times, samples pooled: a slow phase of a shared machine spreads
        # over the sizes instead of bending the curve at one of them
        samples = [{name: [] for name in columns} for _ in cases]
        for _ in range(passes):
            for case, pooled in zip(cases, samples):
                states, calls_of = case[3], case[4]
                for name, (fn, n) in calls_of.items():
                    pooled[name] += call_samples_us(fn, states, n // passes)
        results = [(n_links, nj, nv, {name: statistics.median(pooled[name]) for name in columns})
                   for (n_links, nj, nv, _, _), pooled in zip(cases, samples)]
    t_total = time.perf_counter() - t_start

    nv = np.array([r[2] for r in results], dtype=float)
    large = nv >= np.median(nv)

    mode = "quick" if args.quick else "full"
    print(f"# uvms scaling benchmark ({mode}: {len(sizes)} snake vehicles of {sizes[0]} to {sizes[-1]} main "
          f"links; medians of {calls} single calls, controller {ctl_calls}, in {passes} passes over the "
          "sizes; "
          f"{N_STATES} random states per size)")
    print()
    print(environment())
    print(f"Snakes: main links {MAIN_LENGTH_M} m joined by yaw-pitch joints with a {JOINT_LENGTH_M} m joint "
          f"link, radius {RADIUS_M} m, camera at the tip, no thrusters; added mass, linear damping, "
          "restoring.")
    print("Controller: [CameraTask (6, K = 0, D = 100); JointTask over all joints (K = 10, D = 10)], "
          f"`ctl.compute` with J̄̇ (compiled path: {ctl.compiled}); smallest σ_min over the timed states "
          f"{min_sigma:.3g}.")
    print()
    print_table(["main links", "joints", "nv"] + [f"`{c}` [µs]" for c in columns],
                [(n, nj, v, *(fmt(t[c]) for c in columns)) for n, nj, v, t in results],
                "r" * (3 + len(columns)))
    print()
    expected = {"forward_dynamics": "~1 (ABA, O(n))", "mass_matrix": "~2 (CRBA, O(n²))",
                "dynamics_terms": "→ 3 (assembled as Σᵢ Jᵢᵀ(·)Jᵢ over the bodies)",
                "rk4_step": "~1 (4 × ABA)",
                "ctl.compute": "→ 3 at large n (dense factorizations)"}
    fits = []
    for c in columns:
        t = np.array([r[3][c] for r in results])
        fits.append((f"`{c}`", f"{fit_exponent(nv, t):.2f}", f"{fit_exponent(nv[large], t[large]):.2f}",
                     expected[c]))
    print("Fitted exponent p of time ∝ nv^p (least squares on log-log; larger half: "
          f"nv ≥ {nv[large].min():g}):")
    print()
    print_table(["quantity", "p (all sizes)", "p (larger half)", "expected"], fits, "lrrl")
    print()
    print("At small sizes the fixed cost of a call from Python (argument checks, numba dispatch,")
    print("allocation of the results) is a large share of the time, so the fitted exponents sit below")
    print("the asymptotic ones; the larger half is closer to them.")
    print(f"Import: {t_import:.2f} s; first calls of the first size (JIT compile or cache load): "
          f"{t_warm:.2f} s; all sizes: {t_total:.1f} s.")
    return 0


if __name__ == "__main__":
    run_main(main)
