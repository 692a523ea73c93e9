"""The log of a run as data: named channel blocks, their columns, and the one row writer both loops call.

A scenario declares its log as a sequence of :class:`Block` s (the state, a frame's pose error against a target
pose, image features, a camera twist, the set tasks, the actuators, the saturation flag, σ_min of some levels).
:class:`LogSpec` turns them into the column names of ``trajectory.csv`` (units in the names) and into the int
program that :func:`write_row` interprets, so the Python reference loop and the compiled chunk write every row
through the same kernel, in the same order, with the same arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uvms.dynamics.kernels import frame_pose_kernel
from uvms.geometry.contact import CLEARANCE, FORCE
from uvms.spatial import jit, quat_to_rotation, rotation_log, rotation_to_rpy

# block codes of the log program
(STATE, FRAME_POSE, FEATURES, TWIST, SET_TASKS, ACTUATORS, SATURATED, SIGMA_MIN, FILTERED_FEATURES, OBSERVER, CONTACT,
 PROBE) = range(12)


def expand(prefix: str, n: int, unit: str = "") -> list[str]:
    """[prefix_1_unit, …, prefix_n_unit]."""
    suffix = f"_{unit}" if unit else ""
    return [f"{prefix}_{i + 1}{suffix}" for i in range(n)]


@dataclass(frozen=True)
class Block:
    """One channel block of the log.

    ``kind`` is one of the block codes. ``name`` prefixes the columns of a FRAME_POSE block (``camera`` →
    ``camera_x_m`` …) and of a TWIST block (``ibvs`` → ``ibvs_vx_m_s`` …). ``frame`` (the plant frame whose pose is
    logged) and ``target`` (its 4×4 reference pose, world frame) belong to FRAME_POSE; ``names`` are the set tasks
    (SET_TASKS, with their ``quantities``: ``("distance", "m")`` gives ``obstacle_distance_m``), the levels
    (SIGMA_MIN) or the environment bodies (CONTACT: ``<body>_clearance_m``, the smallest distance of the hull to
    the body, and ``<body>_contact_force_N``, the magnitude of its total contact force); ``count`` is the number
    of image points (FEATURES, FILTERED_FEATURES). FILTERED_FEATURES logs ‖p_f − p*‖ of the sensor's low-pass
    filtered features (``feature_error_filtered``); OBSERVER the controller's estimate τ̂_ext (base force [N] and
    moment [N m] in the base frame, joint torques [N m]) and whether its compensation is frozen.
    """

    kind: int
    name: str = ""
    frame: int = -1
    target: np.ndarray | None = None
    names: tuple[str, ...] = ()
    quantities: tuple[tuple[str, str], ...] = ()
    count: int = 0
    params: tuple[float, ...] = ()


def state_block() -> Block:
    return Block(STATE)


def frame_pose_block(name: str, frame: int, target_pose) -> Block:
    return Block(FRAME_POSE, name=name, frame=frame, target=np.array(target_pose, dtype=float))


def features_block(n_points: int) -> Block:
    return Block(FEATURES, count=n_points)


def twist_block(name: str) -> Block:
    return Block(TWIST, name=name)


def set_tasks_block(names: Sequence[str], quantities: Sequence[tuple[str, str]]) -> Block:
    return Block(SET_TASKS, names=tuple(names), quantities=tuple(quantities))


def sigma_block(levels: Sequence[str]) -> Block:
    return Block(SIGMA_MIN, names=tuple(levels))


def filtered_features_block(n_points: int) -> Block:
    return Block(FILTERED_FEATURES, count=n_points)


def observer_block() -> Block:
    return Block(OBSERVER)


def observer_columns(n_joints: int) -> list[str]:
    """The OBSERVER block's columns: τ̂_ext (base wrench in the base frame, joint torques), the freeze flag."""
    base = [f"tau_ext_{c}" for c in ("fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm")]
    return base + expand("tau_ext_joint", n_joints, "Nm") + ["compensation_frozen"]
def contact_block(bodies: Sequence[str]) -> Block:
    return Block(CONTACT, names=tuple(bodies))


def probe_block(frame: int, length_m: float, T_world_funnel, seat_body: int, target_force_N: float) -> Block:
    """A probe ``length_m`` ahead of ``frame`` along its z axis, in a funnel whose pose is ``T_world_funnel`` (x
    its axis, out of the station): the tip in the funnel frame, ``probe_axial_m`` (along the axis, 0 at the
    seat), ``probe_y_m`` and ``probe_z_m`` (across it), ``probe_radial_m`` (its distance from the axis) and ``latch_force_error_N`` (|the contact force of the body
    ``seat_body`` (an index of the contact block's bodies) − ``target_force_N``|)."""
    return Block(PROBE, name="probe", frame=frame, target=np.array(T_world_funnel, dtype=float), count=seat_body,
                 params=(float(length_m), float(target_force_N)))


@dataclass(frozen=True, eq=False)
class LogSpec:
    """The blocks of a run's log for a vehicle of ``n_joints`` joints and ``n_thrusters`` thrusters.

    ``columns`` are the column names; ``program`` (n_blocks, 2) = [code, argument] rows for :func:`write_row`
    (the argument: the target index of a FRAME_POSE or PROBE block, the point count of FEATURES, the number of set
    tasks or of logged levels); ``frames`` (n_targets,) and ``targets`` (n_targets, 4, 4) the frames and poses of
    those blocks, ``params`` (n_targets, 3) their numbers (a PROBE block's length, target force and seat body);
    ``sigma_levels`` the level names whose σ_min is logged, in order.
    """

    blocks: tuple[Block, ...]
    n_joints: int
    n_thrusters: int
    columns: tuple[str, ...] = field(init=False)
    program: np.ndarray = field(init=False)
    frames: np.ndarray = field(init=False)
    targets: np.ndarray = field(init=False)
    params: np.ndarray = field(init=False)

    def __post_init__(self):
        cols, program, frames, targets, params = [], [], [], [], []
        n, nu = self.n_joints, self.n_thrusters
        for b in self.blocks:
            if b.kind == STATE:
                cols += ["t_s", "base_x_m", "base_y_m", "base_z_m", "base_roll_rad", "base_pitch_rad",
                         "base_yaw_rad", "base_qw", "base_qx", "base_qy", "base_qz"]
                cols += expand("theta", n, "rad")
                cols += ["base_u_m_s", "base_v_m_s", "base_w_m_s", "base_p_rad_s", "base_q_rad_s", "base_r_rad_s"]
                cols += expand("theta_dot", n, "rad_s")
                arg = 0
            elif b.kind == FRAME_POSE:
                cols += [f"{b.name}_x_m", f"{b.name}_y_m", f"{b.name}_z_m", f"{b.name}_position_error_m",
                         f"{b.name}_attitude_error_deg"]
                arg = len(targets)
                frames.append(b.frame)
                targets.append(b.target)
                params.append((0.0, 0.0, 0.0))
            elif b.kind == PROBE:
                cols += ["probe_axial_m", "probe_y_m", "probe_z_m", "probe_radial_m", "latch_force_error_N"]
                arg = len(targets)
                frames.append(b.frame)
                targets.append(b.target)
                params.append((*b.params, float(b.count)))
            elif b.kind == FEATURES:
                cols.append("feature_error_norm")
                for i in range(b.count):
                    cols += [f"feature_u_{i + 1}", f"feature_v_{i + 1}"]
                arg = b.count
            elif b.kind == TWIST:
                cols += [f"{b.name}_{c}" for c in ("vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s")]
                arg = 6
            elif b.kind == SET_TASKS:
                for name, (quantity, unit) in zip(b.names, b.quantities):
                    u = f"_{unit}" if unit else ""
                    rate = f"_{unit}_s" if unit else "_per_s"
                    acc = f"_{unit}_s2" if unit else "_per_s2"
                    cols += [f"{name}_{quantity}{u}", f"{name}_{quantity}_rate{rate}",
                             f"{name}_prior_acceleration{acc}", f"{name}_task_active"]
                cols += ["excluded_joint" + ("" if i == 0 else f"_{i + 1}") for i in range(len(b.names))]
                cols.append("blend_alpha")
                arg = len(b.names)
            elif b.kind == ACTUATORS:
                cols += expand("thrust", nu, "N") + expand("joint_torque", n, "Nm")
                arg = nu + n
            elif b.kind == SATURATED:
                cols.append("saturated")
                arg = 1
            elif b.kind == SIGMA_MIN:
                cols += [f"sigma_min_{name}" for name in b.names]
                arg = len(b.names)
            elif b.kind == FILTERED_FEATURES:
                cols.append("feature_error_filtered")
                arg = b.count
            elif b.kind == OBSERVER:
                cols += observer_columns(n)
                arg = 6 + n
            elif b.kind == CONTACT:
                for name in b.names:
                    cols += [f"{name}_clearance_m", f"{name}_contact_force_N"]
                arg = len(b.names)
            else:
                raise ValueError(f"unknown log block kind {b.kind}")
            program.append((b.kind, arg))
        if len(set(cols)) != len(cols):
            raise ValueError(f"duplicate log columns in {cols}")
        object.__setattr__(self, "columns", tuple(cols))
        object.__setattr__(self, "program", np.array(program, dtype=np.int64).reshape(-1, 2))
        object.__setattr__(self, "frames", np.array(frames, dtype=np.int64))
        object.__setattr__(self, "targets", np.array(targets, dtype=float).reshape(-1, 4, 4))
        object.__setattr__(self, "params", np.array(params, dtype=float).reshape(-1, 3))

    @property
    def sigma_levels(self) -> tuple[str, ...]:
        return next((b.names for b in self.blocks if b.kind == SIGMA_MIN), ())

    def index(self, column: str) -> int:
        return self.columns.index(column)


@jit
def write_row(row, program, frames, targets, params, body, frame_table, ints, t, q, zeta, p, p_star, twist,
              set_values, set_active, excluded, blend, u, saturated, sigma, p_filtered, observer, contact):
    """One row of the log in the order of ``program`` (:class:`LogSpec`).

    ``set_values`` (n_set, 3) = [σ, σ̇, σ̈_prior] per set task, ``set_active`` and ``excluded`` (n_set,) the
    activity flags and the excluded joints (1-based, 0: none), ``sigma`` the logged σ_min values, ``p_filtered``
    the filtered features, ``observer`` = [τ̂_ext (nv), frozen], ``contact`` the plant's contact state at q, ζ
    (:attr:`uvms.sim.parts.Plant.stats`, one row per body). FRAME_POSE
    computes the frame pose of the plant (``body``, ``frame_table``, ``ints``) at q: position, ‖p − p_target‖ [m]
    and the angle of R_targetᵀR [deg].
    """
    nq, nv = q.shape[0], zeta.shape[0]
    k = 0
    for b in range(program.shape[0]):
        code, arg = program[b, 0], program[b, 1]
        if code == STATE:
            row[k] = t
            rpy = rotation_to_rpy(quat_to_rotation(q[3:7]))
            for j in range(3):
                row[k + 1 + j] = q[j]
                row[k + 4 + j] = rpy[j]
            for j in range(3, nq):  # quaternion, then the joint angles
                row[k + 4 + j] = q[j]
            k += 4 + nq
            for j in range(nv):
                row[k + j] = zeta[j]
            k += nv
        elif code == FRAME_POSE:
            R, pf = frame_pose_kernel(body, frame_table, ints, q, frames[arg])
            T = targets[arg]
            d = 0.0
            for j in range(3):
                row[k + j] = pf[j]
                d += (pf[j] - T[j, 3]) ** 2
            row[k + 3] = math.sqrt(d)
            E = np.empty((3, 3))  # R_targetᵀ R
            for r in range(3):
                for c in range(3):
                    E[r, c] = T[0, r] * R[0, c] + T[1, r] * R[1, c] + T[2, r] * R[2, c]
            phi = rotation_log(E)
            row[k + 4] = math.degrees(math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2))
            k += 5
        elif code == FEATURES:
            e = 0.0
            for j in range(2 * arg):
                e += (p[j] - p_star[j]) ** 2
                row[k + 1 + j] = p[j]
            row[k] = math.sqrt(e)
            k += 1 + 2 * arg
        elif code == TWIST:
            for j in range(6):
                row[k + j] = twist[j]
            k += 6
        elif code == SET_TASKS:
            for i in range(arg):
                row[k], row[k + 1], row[k + 2] = set_values[i, 0], set_values[i, 1], set_values[i, 2]
                row[k + 3] = set_active[i]
                k += 4
            for i in range(arg):
                row[k + i] = excluded[i]
            row[k + arg] = blend
            k += arg + 1
        elif code == ACTUATORS:
            for j in range(arg):
                row[k + j] = u[j]
            k += arg
        elif code == SATURATED:
            row[k] = saturated
            k += 1
        elif code == SIGMA_MIN:
            for j in range(arg):
                row[k + j] = sigma[j]
            k += arg
        elif code == FILTERED_FEATURES:
            e = 0.0
            for j in range(2 * arg):
                e += (p_filtered[j] - p_star[j]) ** 2
            row[k] = math.sqrt(e)
            k += 1
        elif code == OBSERVER:
            for j in range(arg + 1):
                row[k + j] = observer[j]
            k += arg + 1
        elif code == PROBE:
            R, pf = frame_pose_kernel(body, frame_table, ints, q, frames[arg])
            T = targets[arg]
            length, target, seat = params[arg, 0], params[arg, 1], int(params[arg, 2])
            d = np.empty(3)  # the tip in the funnel frame
            for c in range(3):
                d[c] = 0.0
                for r in range(3):
                    d[c] += T[r, c] * (pf[r] + length * R[r, 2] - T[r, 3])
            row[k], row[k + 1], row[k + 2] = d[0], d[1], d[2]
            row[k + 3] = math.sqrt(d[1] ** 2 + d[2] ** 2)
            force = math.sqrt(contact[seat, FORCE] ** 2 + contact[seat, FORCE + 1] ** 2 + contact[seat, FORCE + 2] ** 2)
            row[k + 4] = abs(force - target)
            k += 5
        else:  # CONTACT
            for j in range(arg):
                row[k] = contact[j, CLEARANCE]
                row[k + 1] = math.sqrt(contact[j, FORCE] ** 2 + contact[j, FORCE + 1] ** 2 + contact[j, FORCE + 2] ** 2)
                k += 2


@jit
def criteria_met(row, columns, thresholds):
    """Whether every logged value ``row[columns[i]]`` is below ``thresholds[i]`` (the events of a mission, e.g.
    docked; both loops check through it)."""
    for i in range(columns.shape[0]):
        if not row[columns[i]] < thresholds[i]:
            return False
    return True
