"""Benchmark of the distance queries against one plant RK4 step (not a test; always exits 0).

The vehicle's default hull (9 link capsules, ``uvms.model.shapes.default_hull``) against three environment shapes:
the docking scenario's spherical obstacle, its station as a box behind the docking face, and a seabed plane 2.6 m
below the vehicle: 27 pairs at one configuration (signed distance, witnesses, normal, Jacobian row and J̇ζ of every
pair within the margin). Scenes:

* "docking start": the default docking scenario's initial state (C-shape) with a 0.5 m margin (the broad phase
  skips the pairs farther apart);
* "every pair": the same state with no margin (all 27 narrow phases and Jacobian rows);
* "close": the vehicle lowered to 0.3 m above the seabed and shifted next to the obstacle, margin 0.5 m.

Each is timed two ways: one compiled call (``uvms.geometry.distance.pair_distances``) inside a compiled loop,
against one RK4 step inside a compiled rollout (``rk4_rollout_kernel``), and one Python call
(``DistanceQuery.__call__``, which also copies the results) against one ``rk4_step`` call. The plant is
``load_vehicle("aiauv")`` (added mass, linear damping, restoring), dt = 10 ms.

The contact part of the plant (``uvms.geometry.contact``) is timed the same way: the contact state that every
control period evaluates (``contact_state``: the exact clearance of every body, and the contact forces), in the
same scenes, against one RK4 step (target ≤ 10 %); and one RK4 substep with contact (every stage evaluating the
contact force) against one without, in contact. Last, whole runs of the default docking scenario with contact on
(as packaged) and with ``contact.enabled = false`` (the distances only) give the real-time factor (target ≥ 100).

    /work/venv/bin/python bench/contact.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

try:
    from _common import (
        call_samples_us,
        environment,
        fmt,
        interleaved_medians,
        print_table,
        round_samples_us,
        run_main,
    )
except ImportError:  # imported as bench.contact
    from bench._common import (
        call_samples_us,
        environment,
        fmt,
        interleaved_medians,
        print_table,
        round_samples_us,
        run_main,
    )

TARGET_RATIO = 0.10
TARGET_RTF = 100.0
DT_S = 0.01
LOOP = 2000  # calls per compiled round
PASSES = 5


def scenes(model):
    """(name, q, ζ, environment shapes, margin) of the benchmark scenes."""
    from uvms.model.shapes import Box, PlacedShape, Sphere, seabed
    from uvms.spatial import rpy_to_quat

    q = model.neutral_configuration()
    q[0:3] = [0.5, -0.3, 0.4]
    q[3:7] = rpy_to_quat(0.0, 0.0, math.radians(10.0))
    q[7:] = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0])
    zeta = np.random.default_rng(0).normal(0.0, 0.1, model.nv)
    obstacle = PlacedShape("obstacle", Sphere(0.3), None, np.eye(3), (-1.2, -0.55, 0.25))
    station = PlacedShape("station", Box((0.25, 0.6, 0.6)), None, np.eye(3), (-3.25, 1.876, 0.0))
    environment = [obstacle, station, seabed(3.0)]
    close_q = q.copy()
    close_q[0:3] = [-0.6, -0.8, 0.2]
    close_environment = [obstacle, station, seabed(0.2 + 0.09 + 0.3)]
    return [("docking start, margin 0.5 m", q, zeta, environment, 0.5),
            ("every pair (no margin)", q, zeta, environment, math.inf),
            ("close to obstacle and seabed, margin 0.5 m", close_q, zeta, close_environment, 0.5)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a rough figure in seconds)")
    args = parser.parse_args(argv)
    rounds, calls = (10, 2000) if args.quick else (40, 20000)

    t0 = time.perf_counter()
    from uvms import load_vehicle
    from uvms.dynamics.integrator import rk4_rollout_kernel, rk4_step
    from uvms.geometry import DistanceQuery
    from uvms.geometry.contact import (
        STATS_WIDTH,
        ContactModel,
        Material,
        contact_rollout,
        contact_state,
        contact_state_workspace,
    )
    from uvms.geometry.distance import pair_distances
    from uvms.model.shapes import default_hull
    from uvms.scenarios import load_scenario
    from uvms.scenarios.run import simulate, summarize
    from uvms.spatial import jit

    @jit
    def state_loop(body, ints, contact, q, zeta, stats, n):
        ws = contact_state_workspace(ints[0], zeta.shape[0])
        for _ in range(n):
            contact_state(body, ints, contact, q, zeta, stats, ws)
        return stats[0, 0]

    @jit
    def pair_loop(body, ints, vehicle, env, q, zeta, margin, out, ws, n):
        found = 0
        for _ in range(n):
            found = pair_distances(body, ints, vehicle, env, q, zeta, margin, out, ws)
        return found

    t_import = time.perf_counter() - t0
    model = load_vehicle("aiauv")
    body, _, ints, vc = model.arrays
    hull = default_hull(model)
    tau = np.zeros(model.nv)

    t = time.perf_counter()
    cases = []
    for name, q, zeta, env, margin in scenes(model):
        query = DistanceQuery(model, hull, env, margin_m=margin)
        result = query(q, zeta)
        pair_loop(body, ints, query.vehicle_rows, query.environment_rows, q, zeta, margin, query.output,
                  query.workspace, 1)
        cases.append((name, q, zeta, query, result))
    q0, zeta0 = cases[0][1], cases[0][2]
    rk4_rollout_kernel(body, ints, vc, q0, zeta0, tau, DT_S, 1)
    rk4_step(model, q0, zeta0, tau, DT_S)
    t_warm = time.perf_counter() - t

    def rk4_compiled():
        return round_samples_us(lambda: rk4_rollout_kernel(body, ints, vc, q0, zeta0, tau, DT_S, LOOP),
                                rounds // PASSES, LOOP)

    def rk4_python():
        return call_samples_us(lambda: rk4_step(model, q0, zeta0, tau, DT_S), calls=calls // PASSES)

    samplers = [rk4_compiled, rk4_python]
    contacts = []
    for _, q, zeta, query, _ in cases:
        model_contact = ContactModel.of(model, query.environment_shapes, [Material()] * len(query.environment_shapes))
        program = model_contact.program(DT_S)
        stats = np.empty((len(query.environment_shapes), STATS_WIDTH))
        state_loop(body, ints, program, q, zeta, stats, 1)
        contacts.append((program, stats))

        def state(q=q, zeta=zeta, program=program, stats=stats):
            return round_samples_us(lambda: state_loop(body, ints, program, q, zeta, stats, LOOP), rounds // PASSES,
                                    LOOP)

        samplers.append(state)
    # in contact: the C-shape lowered 5 mm into the seabed (several capsules touch)
    q_in = q0.copy()
    program_in = ContactModel.of(model, [cases[0][3].environment_shapes[2]], [Material()]).program(DT_S)
    stats_in = np.empty((1, STATS_WIDTH))
    state_loop(body, ints, program_in, q_in, zeta0, stats_in, 1)
    q_in[2] += stats_in[0, 0] + 0.005
    acc_in = np.zeros((2, 3))
    contact_rollout(model.arrays, program_in, q_in, zeta0, tau, 1e-3, 1, acc_in)

    def rk4_in_contact():
        return round_samples_us(lambda: contact_rollout(model.arrays, program_in, q_in, zeta0, tau, 1e-3, LOOP,
                                                        acc_in), rounds // PASSES, LOOP)

    def rk4_plain_short():
        return round_samples_us(lambda: rk4_rollout_kernel(body, ints, vc, q_in, zeta0, tau, 1e-3, LOOP),
                                rounds // PASSES, LOOP)

    samplers += [rk4_in_contact, rk4_plain_short]
    for _, q, zeta, query, _ in cases:
        def compiled(q=q, zeta=zeta, query=query):
            return round_samples_us(lambda: pair_loop(body, ints, query.vehicle_rows, query.environment_rows, q,
                                                      zeta, query.margin_m, query.output, query.workspace, LOOP),
                                    rounds // PASSES, LOOP)

        def python(q=q, zeta=zeta, query=query):
            return call_samples_us(lambda: query(q, zeta), calls=calls // PASSES)

        samplers += [compiled, python]
    medians = interleaved_medians(samplers, PASSES)
    t_rk4_compiled, t_rk4_python = medians[0], medians[1]
    t_states = medians[2:2 + len(cases)]
    t_contact_step, t_plain_step = medians[2 + len(cases)], medians[3 + len(cases)]
    stats_in_contact = np.empty((1, STATS_WIDTH))
    state_loop(body, ints, program_in, q_in, zeta0, stats_in_contact, 1)
    samplers_done = 4 + len(cases)
    medians = medians[:2] + medians[samplers_done:]

    runs = {}
    for name, overrides in (("contact on (packaged)", []), ("contact.enabled = false", ["contact.enabled=false"])):
        cfg = load_scenario(overrides=overrides)
        simulate(cfg)  # JIT / cache load
        runs[name] = [summarize(simulate(cfg)) for _ in range(1 if args.quick else 3)]

    mode = "quick" if args.quick else "full"
    print(f"# uvms distance benchmark ({mode}: compiled: medians of {rounds} rounds of {LOOP} calls; Python: "
          f"medians of {calls} calls; in turn, {PASSES} passes)")
    print()
    print(environment())
    print(f"Plant: {model!r}; one RK4 step (dt = {DT_S * 1e3:g} ms): {t_rk4_compiled:.2f} µs in a compiled rollout, "
          f"{t_rk4_python:.2f} µs per `rk4_step` call.")
    print(f"Hull: {len(hull)} capsules (default_hull); environment: sphere obstacle r 0.3 m, station box "
          f"0.5 × 1.2 × 1.2 m, seabed plane.")
    print()
    print("## Distances with Jacobian rows and J̇ζ (pair_distances)")
    print()
    rows = []
    for k, (name, _, _, query, result) in enumerate(cases):
        t_c, t_p = medians[2 + 2 * k], medians[3 + 2 * k]
        ratio_c, ratio_p = t_c / t_rk4_compiled, t_p / t_rk4_python
        finite = result.distance_m[np.isfinite(result.distance_m)]
        closest = f"{finite.min():.3f}" if finite.size else "—"
        rows.append((name, f"{result.n_in_range}/{result.distance_m.size}", closest, fmt(t_c), f"{ratio_c:.3f}",
                     f"{'met' if ratio_c <= TARGET_RATIO else 'MISSED'}", fmt(t_p), f"{ratio_p:.3f}"))
    print_table(["scene", "pairs in range", "closest [m]", "compiled [µs]", "/ RK4 step",
                 f"≤ {TARGET_RATIO:g}", "Python call [µs]", "/ rk4_step call"], rows, "lrrrrlrr")
    print()
    print("A pair in range costs its narrow phase, its Jacobian row (a walk up the link's chain) and its J̇ζ; the")
    print("first pair in range also costs one pass of world-frame body velocities and accelerations. Skipped pairs")
    print("cost a bounding-sphere test. The Python call adds the dispatch of 9 arguments, the checks of q and ζ and one copy of the output.")
    print()
    print("## The plant's contact (uvms.geometry.contact)")
    print()
    rows = []
    for (name, _, _, query, _), t_s, (_, stats) in zip(cases, t_states, contacts):
        ratio = t_s / t_rk4_compiled
        rows.append((name, f"{len(hull)} × {len(query.environment_shapes)}", f"{np.min(stats[:, 0]):.3f}", fmt(t_s),
                     f"{ratio:.3f}", "met" if ratio <= TARGET_RATIO else "MISSED"))
    print_table(["scene", "pairs", "closest [m]", "contact state [µs]", "/ RK4 step", f"≤ {TARGET_RATIO:g}"], rows,
                "lrrrrl")
    print()
    print("The contact state is what every control period evaluates: the exact clearance of each body (a pair is")
    print("skipped when its bound exceeds that body's best distance so far) and the forces of penetrating pairs.")
    print(f"In contact (the C-shape 5 mm into the seabed, {int(stats_in_contact[0, 4])} contact points): one RK4 "
          f"substep with contact {fmt(t_contact_step)} µs against {fmt(t_plain_step)} µs without "
          f"({t_contact_step / t_plain_step:.2f}×); a 10 ms period in contact takes 10 such substeps.")
    print()
    rows = []
    for name, results in runs.items():
        rtf = float(np.median([r["real_time_factor"] for r in results]))
        rows.append((name, fmt(rtf, 1), "met" if rtf >= TARGET_RTF else "MISSED",
                     f"{results[0]['min_hull_clearance_m']:.3f}"))
    print_table(["default docking run", "real-time factor", f"≥ {TARGET_RTF:g}", "min hull clearance [m]"], rows,
                "lrlr")
    print()
    print(f"Import: {t_import:.2f} s; first calls (JIT compile or cache load): {t_warm:.2f} s.")
    return 0


if __name__ == "__main__":
    run_main(main)
