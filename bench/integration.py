"""Benchmark of one plant integration step: uvms RK4 vs MuJoCo's RK4 ``mj_step`` (not a test; always exits 0).

uvms integrates the full AIAUV (added mass inside the mass matrix, linear damping, restoring) with RK4 on the
configuration manifold (``uvms.dynamics.integrator``). MuJoCo integrates a comparable chain built here as MJCF from
the same vehicle description: a free-joint base, the 8 hinges with the same axes and offsets, one cylinder per
link with the same radius and length, the masses, centres of gravity and inertias of the description, and the
ellipsoid fluid model (``fluidshape="ellipsoid"``, sea-water density and viscosity), RK4 at dt = 1 ms.
MuJoCo's fluid model keeps added mass out of the mass matrix (as a force, without the acceleration term), so
it is a speed reference, not a physics one.

Timed: one step per Python call (uvms ``rk4_step``, MuJoCo ``mj_step``: medians of single calls) and one step
inside a compiled rollout of 1000 steps (uvms ``simulate_free``, MuJoCo ``mj_step(..., nstep=1000)``: median
over rounds of the rollout time divided by 1000). uvms and MuJoCo are timed in turn, in several passes.

    /work/venv/bin/python bench/integration.py [--quick]
"""

from __future__ import annotations

import argparse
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
except ImportError:  # imported as bench.integration
    from bench._common import (
        call_samples_us,
        environment,
        fmt,
        interleaved_medians,
        print_table,
        round_samples_us,
        run_main,
    )

DT = 1e-3
ROLLOUT = 1000  # steps per rollout call
TARGET_RATIO = 1.0  # uvms no slower than MuJoCo
N_STATES = 16
PASSES = 5  # uvms and MuJoCo timed in turn, 5 times (see interleaved_medians)


def _v(values) -> str:
    return " ".join(f"{float(x):.17g}" for x in values)


def mjcf_from_description(description, gravity_m_s2: float = 9.81) -> str:
    """The MJCF of the vehicle's chain: free-joint base, one hinge per joint (same axis and offset), one
    cylinder per link (same radius and length) with the ellipsoid fluid model, the description's masses,
    centres of gravity and inertias. RK4 at DT, sea water, no contacts. MuJoCo is z-up: gravity −z."""
    links = description.links
    children = {b: [] for b in range(len(links))}
    for joint in description.joints:
        children[joint.parent].append(joint)

    def body(b, joint, indent):
        link, pad = links[b], " " * indent
        inertia = link.inertia_cog_kg_m2
        full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
        if joint is None:
            lines = [f'{pad}<body name="{link.name}" pos="0 0 0">', f'{pad}  <freejoint name="base"/>']
        else:
            lines = [f'{pad}<body name="{link.name}" pos="{_v(joint.offset_m)}">',
                     f'{pad}  <joint name="{joint.name}" type="hinge" axis="{_v(joint.axis)}"/>']
        lines += [
            f'{pad}  <inertial pos="{_v(link.cog_m)}" mass="{link.mass_kg:.17g}" fullinertia="{_v(full)}"/>',
            (f'{pad}  <geom type="cylinder" fromto="0 0 0 {link.length_m:.17g} 0 0" '
             f'size="{link.radius_m:.17g}" fluidshape="ellipsoid"/>'),
        ]
        for child_joint in children[b]:
            lines += body(child_joint.child, child_joint, indent + 2)
        return lines + [f"{pad}</body>"]

    rho = description.fluid_density_kg_m3
    return "\n".join([
        f'<mujoco model="{description.name}">',
        (f'  <option integrator="RK4" timestep="{DT:g}" density="{rho:g}" viscosity="0.0009" '
         f'gravity="0 0 {-gravity_m_s2:g}">'),
        '    <flag contact="disable"/>',
        "  </option>",
        '  <default><geom contype="0" conaffinity="0" mass="0"/></default>',
        "  <worldbody>",
        *body(0, None, 4),
        "  </worldbody>",
        "</mujoco>",
    ])


def check_chain(mujoco, mj_model, model, rng) -> tuple[float, float]:
    """(max link-pose difference, relative rigid mass-matrix difference) of the MJCF chain against uvms at a
    random configuration with a level base (where MuJoCo's free-joint velocity, world-frame linear, equals
    the uvms base-frame one), uvms without added mass."""
    from uvms import dynamics as dyn

    rigid = model.with_options(added_mass=False)
    q = rigid.neutral_configuration()
    q[0:3] = rng.normal(size=3)
    q[7:] = rng.uniform(-1, 1, rigid.n_joints)
    data = mujoco.MjData(mj_model)
    data.qpos[:] = q
    mujoco.mj_forward(mj_model, data)
    T = dyn.link_poses(rigid, q)
    pose = max(np.abs(T[:, :3, 3] - data.xpos[1:]).max(),
               np.abs(T[:, :3, :3] - data.xmat[1:].reshape(-1, 3, 3)).max())
    M = np.zeros((mj_model.nv, mj_model.nv))
    mujoco.mj_fullM(mj_model, data, M)
    M_uvms = dyn.mass_matrix(rigid, q)
    return float(pose), float(np.abs(M - M_uvms).max() / np.abs(M_uvms).max())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a rough figure in seconds)")
    args = parser.parse_args(argv)
    calls, rounds = (5000, 10) if args.quick else (50000, 50)

    t0 = time.perf_counter()
    from uvms import load_vehicle
    from uvms.dynamics.integrator import rk4_step, simulate_free

    t_import = time.perf_counter() - t0

    model = load_vehicle("aiauv")  # plant model: added mass, linear damping, restoring
    rng = np.random.default_rng(0)
    states = []
    for _ in range(N_STATES):
        q = np.empty(model.nq)
        q[0:3] = rng.uniform(-5, 5, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(-1, 1, model.n_joints)
        states.append((q, rng.normal(0, 0.5, model.nv), rng.normal(0, 10, model.nv)))

    t = time.perf_counter()
    rk4_step(model, *states[0], DT)
    simulate_free(model, *states[0], DT, 1)
    t_warm = time.perf_counter() - t

    rows = []  # (what, uvms call, uvms µs/step, MuJoCo call, MuJoCo µs/step or None, ratio, target)

    def uvms_call():
        return call_samples_us(lambda q, z, tau: rk4_step(model, q, z, tau, DT), states, calls // PASSES)

    def uvms_roll():
        return round_samples_us(lambda: simulate_free(model, *states[0], DT, ROLLOUT), rounds // PASSES,
                                ROLLOUT)

    q_end, zeta_end = simulate_free(model, *states[0], DT, ROLLOUT)
    uvms_finite = bool(np.all(np.isfinite(q_end)) and np.all(np.isfinite(zeta_end)))

    try:
        import mujoco

        mj_version = mujoco.__version__
    except ImportError:
        mujoco, mj_version = None, None

    t_mj_call = t_mj_roll = None
    mj_finite = None
    if mujoco is None:
        (t_uvms_call,) = interleaved_medians([uvms_call], PASSES)
        (t_uvms_roll,) = interleaved_medians([uvms_roll], PASSES)
    else:
        mj_model = mujoco.MjModel.from_xml_string(mjcf_from_description(model.description))
        assert (mj_model.nq, mj_model.nv) == (model.nq, model.nv), "the MJCF chain does not match the vehicle"
        chain_check = check_chain(mujoco, mj_model, model, rng)

        def load_state(data, state):
            # same layout (quaternion w first); the free joint's linear velocity is in the world frame in
            # MuJoCo and in the base frame in uvms: comparable work, not the same trajectory
            q, zeta, tau = state
            data.qpos[:] = q
            data.qvel[:] = zeta
            data.qfrc_applied[:] = tau
            mujoco.mj_forward(mj_model, data)

        datas = []
        for state in states:
            data = mujoco.MjData(mj_model)
            load_state(data, state)
            datas.append(data)
        mujoco.mj_step(mj_model, datas[0])
        roll_data = mujoco.MjData(mj_model)
        # each of the N_STATES data advances calls / N_STATES steps (≤ 2 s of simulated time)

        def mj_call():
            return call_samples_us(lambda data: mujoco.mj_step(mj_model, data), [(d,) for d in datas],
                                   calls // PASSES)

        def mj_roll():
            return round_samples_us(lambda: mujoco.mj_step(mj_model, roll_data, nstep=ROLLOUT),
                                    rounds // PASSES, ROLLOUT, setup=lambda: load_state(roll_data, states[0]))

        t_uvms_call, t_mj_call = interleaved_medians([uvms_call, mj_call], PASSES)
        t_uvms_roll, t_mj_roll = interleaved_medians([uvms_roll, mj_roll], PASSES)
        mj_finite = bool(np.all(np.isfinite(roll_data.qpos)) and np.all(np.isfinite(roll_data.qvel)))

    def verdict(t_uvms, t_mj):
        if t_mj is None:
            return "—", ""
        ratio = t_uvms / t_mj
        return f"{ratio:.2f}", f"≤ {TARGET_RATIO:g} ({'met' if ratio <= TARGET_RATIO else 'MISSED'})"

    rows.append(("one step per Python call", "`rk4_step`", t_uvms_call, "`mj_step`", t_mj_call,
                 *verdict(t_uvms_call, t_mj_call)))
    rows.append((f"one step inside a {ROLLOUT}-step call", f"`simulate_free(..., {ROLLOUT})`", t_uvms_roll,
                 f"`mj_step(..., nstep={ROLLOUT})`", t_mj_roll, *verdict(t_uvms_roll, t_mj_roll)))

    mode = "quick" if args.quick else "full"
    print(f"# uvms integration step benchmark ({mode}: single calls: medians of {calls}; rollouts: "
          f"medians of {rounds} rounds of {ROLLOUT} steps; uvms and MuJoCo in turn, {PASSES} passes; RK4, "
          f"dt = {DT * 1e3:g} ms)")
    print()
    print(environment(MuJoCo=mj_version))
    print(f"uvms: {model!r}, RK4 on the manifold, added mass inside M.")
    if mujoco is not None:
        print(f"MuJoCo: MJCF built from the same description: {mj_model.nbody - 1} bodies, nq {mj_model.nq}, "
              f"nv {mj_model.nv}, free joint + {mj_model.njnt - 1} hinges, cylinders (r, L of the links), "
              'ellipsoid fluid model (density 1026, viscosity 0.0009), `integrator="RK4"`, contacts off.')
        print(f"Same chain: link poses agree with uvms to {chain_check[0]:.1e}, the rigid mass matrix (uvms "
              f"without added mass, level base) to {chain_check[1]:.1e} relative.")
    print()
    print_table(
        ["step", "uvms call", "uvms [µs/step]", "MuJoCo call", "MuJoCo [µs/step]", "ratio uvms/MuJoCo",
         "target"],
        [(what, uc, fmt(tu), mc, fmt(tm), ratio, target) for what, uc, tu, mc, tm, ratio, target in rows],
        "llrlrrl",
    )
    print()
    print("MuJoCo is a speed reference, not a physics one: its ellipsoid fluid model is a force model")
    print("that keeps the added mass out of the mass matrix and drops the acceleration term (its fluid")
    print("force depends on the velocities only), whereas uvms puts the 6×6 added mass of every link")
    print("inside M (articulated-body algorithm with general body inertias) and so gets the added-mass")
    print("inertia right. Gravity and restoring differ too (MuJoCo: z-up, no buoyancy in this model),")
    print("which does not change the cost of a step. Both evaluate the forward dynamics four times per")
    print("RK4 step.")
    finite = f"uvms {'finite' if uvms_finite else 'NOT FINITE'}"
    if mj_finite is not None:
        finite += f", MuJoCo {'finite' if mj_finite else 'NOT FINITE'}"
    print()
    print(f"State after a {ROLLOUT}-step rollout: {finite}.")
    print(f"Import of uvms and the integrator: {t_import:.2f} s; first rk4_step + simulate_free (JIT compile "
          f"or cache load): {t_warm:.2f} s.")
    return 0


if __name__ == "__main__":
    run_main(main)
