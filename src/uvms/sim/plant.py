"""The plant part: the simulated vehicle over one control period, with its contact with the environment.

The actuators' force is held over the period (ZOH). Far from contact the period is ``substeps`` RK4 steps of
``dt_s``; near contact (:func:`~uvms.geometry.contact.near_contact`) it runs in the contact substeps, each RK4
stage with its own contact force (:func:`~uvms.geometry.contact.contact_rollout`). The contact state at the
period's start is what the log records; the accumulators (the smallest clearance, the largest force, the time in
contact per body, over every contact substep) are the plant's part of the run's summary.

:func:`plant_stage` is the period in compiled code, for both loops. A plant with external force sources in Python
(:class:`ExternalForce`), or a period of more RK4 substeps than :data:`CHUNK_SUBSTEPS`, runs in Python
(:meth:`Plant.step`): in slices of substeps with a safe point after each (an interrupt held by the engine ends
even a period of very many substeps within tens of milliseconds; the slices give the same result as one call).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uvms.dynamics.integrator import rk4_rollout_path_kernel
from uvms.geometry.contact import (
    ACC_CLEARANCE,
    ACC_WIDTH,
    CLEARANCE,
    FORCE,
    NORMAL_SUM,
    PRESSURE,
    STATS_WIDTH,
    ContactModel,
    accumulate,
    contact_rollout,
    contact_state,
    contact_state_workspace,
    near_contact,
)
from uvms.interrupts import safe_point
from uvms.model.vehicle import VehicleModel
from uvms.records import copy_matrix, copy_vector, record
from uvms.sim import channels as ch
from uvms.spatial import inlined, jit

CHUNK_SUBSTEPS = 2000
"""RK4 substeps per call of a compiled kernel at most (about 10-40 ms): held interrupts are delivered between
calls, so a tiny ``dt_s`` still stops within that time (the engine's compiled chunks keep to it too)."""

PlantParams = record("PlantParams", "model dt_s substeps period_s contact", """The plant's constants: its
:class:`~uvms.model.vehicle.ModelArrays`, the RK4 step [s] and substeps of a control period, the period [s], and
its :class:`~uvms.geometry.contact.ContactProgram` (None: no environment bodies).""")

PlantState = record("PlantState", "stats acc workspace", """What the plant carries from period to period: the
contact state at the last period's start (one row per body: clearance, force (3), points), the run's
accumulators (one row per body and one for all: smallest clearance, largest force, time in contact) and the
contact kernels' scratch.""")


_PlantIO = record("_PlantIO", "applied q_next zeta_next stats acc", """What the plant's stage reads and writes of a
period (the loop's :data:`~uvms.sim.loop.PeriodIO` has the same fields), for a plant alone.""")


class ExternalForce(Protocol):
    """A source of external generalized force τ_ext (nv) acting on the plant (a tether, a user's force)."""

    def generalized_force(self, model: VehicleModel, q: np.ndarray, zeta: np.ndarray, t: float) -> np.ndarray:
        """τ_ext at (q, ζ, t), in the convention of τ (base wrench in the base frame, then joint torques)."""


@inlined
def plant_stage(plant, state, q, zeta, io):
    """One control period under the held ``io.applied``: (q, ζ) at its end into ``io.q_next``, ``io.zeta_next``;
    with contact, the contact state at its start into ``io.stats`` and the accumulators, folded, into ``io.acc``
    (committed with the period). The kernel gets only the five arrays of the period it reads and writes
    (docs/engine.md, "What a period costs")."""
    _rollout(plant.contact, plant, state, q, zeta, _PlantIO(io.applied, io.q_next, io.zeta_next, io.stats, io.acc))


@jit
def _rollout(contact, plant, state, q, zeta, io):
    """The period's RK4 substeps: ``substeps`` of ``dt_s`` without contact, as a plant without bodies takes
    them, unless the contact state at the period's start (exact, into ``io.stats``, folded into ``io.acc``) is
    near contact (:func:`~uvms.geometry.contact.near_contact`); then the contact substeps of h = period / n_c."""
    m = plant.model
    if contact is None:
        q1, z1, _ = rk4_rollout_path_kernel(m.body, m.ints, m.current, q, zeta, io.applied, plant.dt_s,
                                           plant.substeps)
    else:
        copy_matrix(io.acc, state.acc)
        contact_state(m.body, m.ints, contact, q, zeta, io.stats, state.workspace)
        accumulate(io.acc, io.stats, 0.0)
        if near_contact(contact, zeta, plant.period_s, io.stats):
            n_c = max(plant.substeps, contact.substeps)
            q1, z1, _ = contact_rollout(m, contact, q, zeta, io.applied, plant.period_s / n_c, n_c, io.acc)
        else:
            q1, z1, _ = rk4_rollout_path_kernel(m.body, m.ints, m.current, q, zeta, io.applied, plant.dt_s,
                                               plant.substeps)
    copy_vector(io.q_next, q1)
    copy_vector(io.zeta_next, z1)


@inlined
def plant_commit(plant, state, io):
    _commit_contact(plant.contact, state, io.stats, io.acc)


@jit
def _commit_contact(contact, state, stats, acc):
    if contact is None:
        return
    copy_matrix(state.stats, stats)
    copy_matrix(state.acc, acc)


@inlined
def plant_log(plant, io, row, o):
    """Per body, at the period's start: the hull's clearance, the magnitude of its contact force, the force and
    its centre of pressure (world)."""
    return _contact_log(plant.contact, io.stats, row, o)


@jit
def _contact_log(contact, stats, row, o):
    if contact is None:
        return o
    for j in range(stats.shape[0]):
        row[o] = stats[j, CLEARANCE]
        row[o + 1] = np.sqrt(stats[j, FORCE] ** 2 + stats[j, FORCE + 1] ** 2 + stats[j, FORCE + 2] ** 2)
        normal = stats[j, NORMAL_SUM]
        for a in range(3):
            row[o + 2 + a] = stats[j, FORCE + a]
            row[o + 5 + a] = stats[j, PRESSURE + a] / normal if normal > 0.0 else np.nan
        o += 8
    return o


@dataclass(eq=False)
class Plant:
    """The simulated vehicle: its model (quadratic drag, current and parameter errors as the scenario sets
    them), ``substeps`` RK4 steps of ``dt_s`` per control period, the contact with the environment's bodies
    (:class:`~uvms.geometry.contact.ContactModel`), and external force sources in Python (held over each
    substep, evaluated at its start; a plant with them runs in Python)."""

    model: VehicleModel
    dt_s: float
    substeps: int
    forces: Sequence[ExternalForce] = ()
    contact: ContactModel | None = None

    def __post_init__(self):
        if self.contact is not None and not self.contact.bodies:
            self.contact = None
        self.body_names = () if self.contact is None else self.contact.body_names
        self.columns = tuple(ch.contact_columns(self.body_names))

    @property
    def period_s(self) -> float:
        return float(self.dt_s) * int(self.substeps)

    @property
    def max_substeps(self) -> int:
        """RK4 substeps of a period at most: the contact substeps when contact forces can act."""
        c = self.contact
        if c is None or not c.enabled:
            return int(self.substeps)
        return max(int(self.substeps), c.substeps(self.period_s))

    @property
    def compiled(self) -> bool:
        """Whether its periods run in :func:`plant_stage` (no force source in Python, few enough substeps)."""
        return not self.forces and self.max_substeps <= CHUNK_SUBSTEPS

    def params(self) -> PlantParams:
        contact = None if self.contact is None else self.contact.program(self.period_s)
        return PlantParams(self.model.arrays, float(self.dt_s), int(self.substeps), self.period_s, contact)

    def new_state(self) -> PlantState:
        n = len(self.body_names)
        acc = np.zeros((n + 1, ACC_WIDTH))
        acc[:, ACC_CLEARANCE] = np.inf
        return PlantState(np.full((n, STATS_WIDTH), np.nan), acc,
                          contact_state_workspace(self.model.n_bodies, self.model.nv))

    def period(self, q, zeta, tau, t: float = 0.0, state: PlantState | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One control period of the plant alone (outside a :class:`~uvms.sim.engine.Simulation`) under the held
        generalized force τ: (q, ζ) at its end. ``state`` (from :meth:`new_state`) gets the contact state at the
        period's start (``state.stats``) and folds the period into the accumulators (``state.acc``); None: a
        state of its own that is dropped."""
        state = self.new_state() if state is None else state
        io = _PlantIO(np.ascontiguousarray(tau, dtype=float), np.empty(self.model.nq), np.empty(self.model.nv),
                      np.empty_like(state.stats), np.empty_like(state.acc))
        q, zeta = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(zeta, dtype=float)
        params = self.params()
        if self.compiled:
            plant_stage(params, state, q, zeta, io)
        else:
            self.step_python(params, state, q, zeta, t, io)
        plant_commit(params, state, io)
        return io.q_next, io.zeta_next

    def step_python(self, params: PlantParams, state: PlantState, q, zeta, t: float, io) -> None:
        """The period in Python (the external force sources, or a period of very many substeps): as
        :func:`plant_stage`, in slices of at most :data:`CHUNK_SUBSTEPS` substeps with a safe point after each."""
        body, _, ints, vc = self.model.arrays
        tau = np.array(io.applied, dtype=float)
        contact = params.contact
        near = False
        if contact is not None:
            io.acc[:, :] = state.acc
            contact_state(body, ints, contact, q, zeta, io.stats, state.workspace)
            accumulate(io.acc, io.stats, 0.0)
            near = near_contact(contact, zeta, params.period_s, io.stats)
        n = self.max_substeps if near else int(self.substeps)
        h = params.period_s / n if near else float(self.dt_s)

        def rollout(q, zeta, force, count):
            if near:
                q, zeta, _ = contact_rollout(self.model.arrays, contact, q, zeta, force, h, count, io.acc)
            else:
                q, zeta, _ = rk4_rollout_path_kernel(body, ints, vc, q, zeta, force, h, count)
            return q, zeta

        for first in range(0, n, CHUNK_SUBSTEPS):
            stop = min(first + CHUNK_SUBSTEPS, n)
            if self.forces:
                for s in range(first, stop):
                    total = tau.copy()
                    for source in self.forces:
                        total += source.generalized_force(self.model, q, zeta, t + s * h)
                    q, zeta = rollout(q, zeta, total, 1)
            else:
                q, zeta = rollout(q, zeta, tau, stop - first)
            safe_point()
        io.q_next[:] = q
        io.zeta_next[:] = zeta

    @staticmethod
    def contact_summary(state: PlantState, body_names) -> tuple[dict, dict]:
        """({"min_hull_clearance_m", "max_contact_force_N", "contact_time_s"} over all bodies (the time: in
        contact with any), the same per body name)."""
        def fields(row):
            return {"min_hull_clearance_m": float(row[0]), "max_contact_force_N": float(row[1]),
                    "contact_time_s": float(row[2])}
        return fields(state.acc[-1]), {name: fields(row) for name, row in zip(body_names, state.acc)}
