"""Benchmark of the uvms dynamics against Pinocchio (not a test; always exits 0).

uvms runs the full AIAUV (added mass, linear damping, restoring); Pinocchio runs its rigid twin (no added
mass, no hydrodynamics: it cannot hold general 6×6 inertias), so the ratios are a conservative comparison.
Each figure is the median over several rounds of the mean time per call inside a round, from Python.

    /work/venv/bin/python bench/dynamics.py [--quick]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

try:
    from _common import mean_per_call_us, run_main
except ImportError:  # imported as bench.dynamics
    from bench._common import mean_per_call_us, run_main

TARGETS = {"forward dynamics": 2.0, "mass matrix": 2.0}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a rough figure in seconds)")
    args = parser.parse_args(argv)
    repetitions, rounds = (500, 5) if args.quick else (5000, 15)

    t0 = time.perf_counter()
    from uvms import dynamics as dyn
    from uvms import load_vehicle
    from uvms.dynamics.integrator import rk4_step, simulate_free

    t_import = time.perf_counter() - t0

    model = load_vehicle("aiauv")  # full model: added mass, damping, restoring
    rng = np.random.default_rng(0)
    states = []
    for _ in range(16):
        q = np.empty(model.nq)
        q[0:3] = rng.uniform(-5, 5, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(-1, 1, model.n_joints)
        states.append((q, rng.normal(0, 0.5, model.nv), rng.normal(0, 10, model.nv)))

    # JIT warm-up (compile, or load numba's cache), timed per entry point
    warmup = {}
    for name, call in [
        ("forward_dynamics", lambda: dyn.forward_dynamics(model, *states[0])),
        ("mass_matrix", lambda: dyn.mass_matrix(model, states[0][0])),
        ("nonlinear_effects", lambda: dyn.nonlinear_effects(model, *states[0][:2])),
        ("dynamics_terms", lambda: dyn.dynamics_terms(model, *states[0][:2])),
        ("rk4_step", lambda: rk4_step(model, *states[0], 1e-3)),
        ("simulate_free", lambda: simulate_free(model, *states[0], 1e-3, 1)),
    ]:
        t = time.perf_counter()
        call()
        warmup[name] = time.perf_counter() - t

    rows = []  # (what, uvms µs, pinocchio µs or None)
    uv = {
        "forward dynamics": (lambda q, z, tau: dyn.forward_dynamics(model, q, z, tau), states),
        "mass matrix": (lambda q, z, tau: dyn.mass_matrix(model, q), states),
        "nonlinear effects": (lambda q, z, tau: dyn.nonlinear_effects(model, q, z), states),
        "M, C, D, g": (lambda q, z, tau: dyn.dynamics_terms(model, q, z), states),
        "RK4 step (1 ms)": (lambda q, z, tau: rk4_step(model, q, z, tau, 1e-3), states),
    }
    pinocchio_calls = {}
    try:
        import pinocchio as pin

        from uvms.model.pinocchio import pinocchio_model, to_pinocchio_configuration

        pm = pinocchio_model(model.description, (0.0, 0.0, model.description.gravity_m_s2))[0]
        pd = pm.createData()
        pin_states = [(to_pinocchio_configuration(q), z, tau) for q, z, tau in states]
        zero = np.zeros(model.nv)

        def pin_terms(q, v, tau):
            pin.crba(pm, pd, q)
            pin.computeCoriolisMatrix(pm, pd, q, v)
            pin.computeGeneralizedGravity(pm, pd, q)

        pinocchio_calls = {
            "forward dynamics": (lambda q, v, tau: pin.aba(pm, pd, q, v, tau), "aba"),
            "mass matrix": (lambda q, v, tau: pin.crba(pm, pd, q), "crba"),
            "nonlinear effects": (lambda q, v, tau: pin.rnea(pm, pd, q, v, zero), "rnea(q, v, 0)"),
            "M, C, D, g": (pin_terms, "crba + computeCoriolisMatrix + computeGeneralizedGravity"),
        }
        pin_version = pin.__version__
    except ImportError:
        pin_version = None

    for what, (fn, args_list) in uv.items():
        t_uvms = mean_per_call_us(fn, args_list, repetitions, rounds)
        t_pin, pin_name = None, ""
        if what in pinocchio_calls:
            pfn, pin_name = pinocchio_calls[what]
            pfn(*pin_states[0])
            t_pin = mean_per_call_us(pfn, pin_states, repetitions, rounds)
        rows.append((what, t_uvms, t_pin, pin_name))

    n_roll = 2000 if args.quick else 20000
    t = time.perf_counter()
    simulate_free(model, *states[0], 1e-3, n_roll)
    t_roll_us = (time.perf_counter() - t) / n_roll * 1e6

    print(
        f"# uvms dynamics benchmark ({'quick' if args.quick else 'full'}: "
        f"{rounds} rounds × {repetitions} calls, "
        "median of the per-round means)"
    )
    print()
    print(
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"Pinocchio {pin_version or 'not installed'}, "
        f"{platform.machine()} ({platform.processor() or 'cpu'})."
    )
    print(f"uvms: {model!r}; Pinocchio: rigid twin (no added mass, no hydrodynamics).")
    print()
    print("| quantity | uvms [µs] | Pinocchio [µs] | Pinocchio call | ratio uvms/Pinocchio | target |")
    print("|---|---:|---:|---|---:|---|")
    for what, t_uvms, t_pin, pin_name in rows:
        ratio = f"{t_uvms / t_pin:.2f}" if t_pin else "—"
        target = TARGETS.get(what)
        verdict = ""
        if target is not None and t_pin:
            verdict = f"≤ {target:g}× ({'met' if t_uvms / t_pin <= target else 'MISSED'})"
        pin_txt = f"{t_pin:.2f}" if t_pin else "—"
        print(f"| {what} | {t_uvms:.2f} | {pin_txt} | {pin_name or '—'} | {ratio} | {verdict} |")
    print(f"| RK4 step inside simulate_free | {t_roll_us:.2f} | — | — | — | |")
    print()
    print(
        f"Import of uvms.dynamics and the integrator: {t_import:.2f} s. JIT warm-up (first call: compile or "
        "load numba's cache), per entry point:"
    )
    print(", ".join(f"{k} {v:.2f} s" for k, v in warmup.items()) + f"; total {sum(warmup.values()):.2f} s.")
    return 0


if __name__ == "__main__":
    run_main(main)
