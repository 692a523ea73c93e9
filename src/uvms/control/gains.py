"""Gains of the baselines from the compliance controller's, in the same physical units (docs/controller.md §10).

Every task axis is mapped on its linearized closed loop **at a nominal configuration** (the start with the joints
at θ_C): the OSF gets the natural frequency and damping ratio that the compliance controller gives the axis, TPIK
(whose cascade of first-order loops has one free gain per axis) its slower pole. At the nominal configuration a
task axis of level i with natural inertia Λ (the diagonal entry of Λ_i), the controller model's own damping δ
(the diagonal of δ_ii = (J̄_i^{M+})ᵀDJ̄_i^{M+}, kept by the compliance law) and the gains K, D closes

    compliance:  Λ ẍ̃ + (D + δ) ẋ̃ + K x̃ = 0.

* **OSF** (Λ_d ẍ̃ + D_osf ẋ̃ + K_osf x̃ = 0; its law cancels δ): Λ_d = Λ, K_osf = K [N/m], D_osf = D + δ [N s/m].
  The desired inertia is the nominal natural one, constant and diagonal (the OSF then decouples the axes and
  keeps them so at every configuration, which the compliance controller does not try to).
* **TPIK** (a CLIK gain g [1/s] on the task, x̃̇ = −g x̃ + J(ζ − ζ_ref), cascaded with a velocity loop of
  bandwidth b [1/s], ė = −b e, whose characteristic polynomial is (s + b)(s + g)): g is the compliance loop's
  slower pole, s² + ((D + δ)/Λ)s + K/Λ = (s + b)(s + g) when its roots are real (K = 0: g = 0 and
  b = (D + δ)/Λ), and its natural frequency √(K/Λ) when they are complex (the cascade cannot oscillate). The
  velocity loop is **uniform**, K_v = k I with k the smallest b of the top level's axes: then A ė = −k A e, so
  every task axis's velocity error decays at k and no level's velocity error reaches another, at any
  configuration (a per-DOF or a configuration-frozen full K_v couples them, and one tuned to every axis's b
  moves the locked whole body for a camera rotation and saturates). k ≥ every g for the packaged gains (5.9 1/s
  against at most 2.3 1/s on the approach, 4.6 against 4.6 in the insertion).

Set tasks are mapped on their own nominal dynamics at the top of the hierarchy: Λ = (JM⁻¹Jᵀ)⁻¹ and
δ = Λ²JM⁻¹DM⁻¹Jᵀ. Off-diagonal gain entries are ignored (the packaged gains are diagonal).

**Gains shaped by the inertia** (:func:`shaped_gains`). A light arm on a heavy vehicle gives a task whose natural
inertia Λ_i spans orders of magnitude and is far from diagonal (the end-effector of a BlueROV2 with an Alpha 5:
eigenvalues from 1e-4 kg m² about the jaw's axis to 25 kg). Diagonal gains tuned in N/m then put some direction's
closed-loop pole D/Λ far beyond what a 100 Hz controller can follow, and the loop diverges within a few periods.
K_i = ω²Λ_i and D_i = 2ζωΛ_i (Λ_i at the nominal configuration) give every direction of the level the same
natural frequency ω and damping ratio ζ there: Λ⁻¹K = ω²I, Λ⁻¹D = 2ζωI. One direction ``e`` may keep a stiffness
of its own, K_e [N/m] (a compliance whose contact force K_e δ is the point, as a push): then K = K_e eeᵀ +
PᵀP K PᵀP with P the projection onto the complement of e, and D likewise with 2ζ√(K_e eᵀΛe) along e.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from uvms import dynamics
from uvms.control.controller import Level, gain_matrix
from uvms.control.hierarchy import decompose
from uvms.control.osf import OSFLevel
from uvms.control.setbased import SetBasedTask
from uvms.control.tpik import TPIKLevel
from uvms.model.vehicle import VehicleModel


@dataclass(frozen=True)
class AxisDynamics:
    """The nominal dynamics of one level's axes (vectors of its dimension)."""

    name: str
    inertia: np.ndarray  # Λ (diagonal of Λ_i) [kg, kg m², ...]
    model_damping: np.ndarray  # δ (diagonal of δ_ii) [N s/m, ...]
    stiffness: np.ndarray  # K
    damping: np.ndarray  # D

    @property
    def natural_frequency(self) -> np.ndarray:
        """ω_n = √(K/Λ) [rad/s]."""
        return np.sqrt(self.stiffness / self.inertia)

    @property
    def damping_ratio(self) -> np.ndarray:
        """(D + δ)/(2√(KΛ)) (inf where K = 0)."""
        with np.errstate(divide="ignore"):
            return (self.damping + self.model_damping) / (2.0 * np.sqrt(self.stiffness * self.inertia))


def nominal_dynamics(model: VehicleModel, q, levels: Sequence[Level]):
    """Per level the nominal axis dynamics of the hierarchy ``levels`` at q (at rest: D is the controller
    model's damping at ζ = 0), and M and the §2 decomposition there (docs/controller.md)."""
    q = np.asarray(q, dtype=float)
    M = dynamics.mass_matrix(model, q)
    _, _, D, _ = dynamics.dynamics_terms(model, q, np.zeros(model.nv))
    jacobians = [lv.task.jacobian(model, q) for lv in levels]
    dec = decompose(M, jacobians)
    Z = dec.Jbar_inv
    delta = Z.T @ D @ Z
    out = []
    for i, lv in enumerate(levels):
        a, b = dec.offsets[i], dec.offsets[i + 1]
        m = lv.task.dim
        out.append(AxisDynamics(lv.name, np.diag(dec.Lam)[a:b].copy(), np.diag(delta)[a:b].copy(),
                                np.diag(gain_matrix(lv.stiffness, m, f"{lv.name}.stiffness")).copy(),
                                np.diag(gain_matrix(lv.damping, m, f"{lv.name}.damping")).copy()))
    return out, M, dec


def level_inertias(model: VehicleModel, q, levels: Sequence[Level]) -> list[np.ndarray]:
    """Per level its natural inertia Λ_i (the level's diagonal block of the §2 decomposition) at q."""
    q = np.asarray(q, dtype=float)
    dec = decompose(dynamics.mass_matrix(model, q), [lv.task.jacobian(model, q) for lv in levels])
    return [dec.Lam[a:b, a:b].copy() for a, b in zip(dec.offsets[:-1], dec.offsets[1:])]


def shaped_gains(inertia, frequency_rad_s: float, damping_ratio: float, axis=None,
                 axis_stiffness: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(K, D) of one level shaped by its natural inertia Λ (module docstring): K = ω²Λ, D = 2ζωΛ; with ``axis``
    (a unit vector of the level's space) that direction gets the stiffness ``axis_stiffness`` and the damping
    2ζ√(K_e eᵀΛe), decoupled from the others."""
    lam = np.atleast_2d(np.asarray(inertia, dtype=float))
    w, z = float(frequency_rad_s), float(damping_ratio)
    K, D = w * w * lam, 2.0 * z * w * lam
    if axis is None:
        return K, D
    e = np.asarray(axis, dtype=float)
    e = e / np.linalg.norm(e)
    P = np.eye(len(e)) - np.outer(e, e)
    k_e = float(axis_stiffness)
    m_e = float(e @ lam @ e)
    return P @ K @ P + k_e * np.outer(e, e), P @ D @ P + 2.0 * z * math.sqrt(k_e * m_e) * np.outer(e, e)


def set_task_dynamics(model: VehicleModel, q, set_task: SetBasedTask) -> AxisDynamics:
    """The nominal dynamics of a scalar set task at the top of the hierarchy, at q."""
    q = np.asarray(q, dtype=float)
    M = dynamics.mass_matrix(model, q)
    _, _, D, _ = dynamics.dynamics_terms(model, q, np.zeros(model.nv))
    J = set_task.task.jacobian(model, q).reshape(1, -1)
    W = np.linalg.solve(M, J.T)  # M⁻¹Jᵀ
    inertia = 1.0 / float((J @ W)[0, 0])
    delta = inertia * inertia * float((W.T @ D @ W)[0, 0])
    return AxisDynamics(set_task.name, np.array([inertia]), np.array([delta]), np.array([set_task.stiffness]),
                        np.array([set_task.damping]))


def tpik_axis_gains(axes: AxisDynamics) -> tuple[np.ndarray, np.ndarray]:
    """(CLIK gain g, velocity-loop bandwidth b) [1/s] per axis (module docstring)."""
    lam, damp, k = axes.inertia, axes.damping + axes.model_damping, axes.stiffness
    g, b = np.zeros(len(lam)), np.zeros(len(lam))
    for j in range(len(lam)):
        disc = damp[j] ** 2 - 4.0 * k[j] * lam[j]
        if disc >= 0.0:
            root = math.sqrt(disc)
            b[j] = (damp[j] + root) / (2.0 * lam[j])
            g[j] = k[j] / (lam[j] * b[j]) if b[j] > 0.0 else 0.0  # the slower root, without cancellation
        else:
            g[j] = b[j] = math.sqrt(k[j] / lam[j])
    return g, b


@dataclass(frozen=True)
class MappedGains:
    """The baselines' gains of one hierarchy and its set tasks (:func:`map_gains`)."""

    levels: tuple[AxisDynamics, ...]  # the nominal dynamics of the inactive hierarchy's levels
    set_tasks: tuple[AxisDynamics, ...]
    tpik_gains: tuple[np.ndarray, ...]  # g per level [1/s]
    tpik_set_gains: tuple[float, ...]
    velocity_gain: float  # k of K_v = k I [1/s]
    velocity_bandwidths: np.ndarray  # b of every axis of the inactive hierarchy [1/s]
    osf_inertias: tuple[np.ndarray, ...]  # Λ_d per level
    osf_dampings: tuple[np.ndarray, ...]  # D + δ per level
    osf_set_inertias: tuple[float, ...]
    osf_set_dampings: tuple[float, ...]


def map_gains(model: VehicleModel, q_nominal, levels: Sequence[Level],
              set_tasks: Sequence[SetBasedTask] = ()) -> MappedGains:
    """The TPIK and OSF gains that match the compliance controller's ``levels`` and ``set_tasks`` at
    ``q_nominal`` (module docstring)."""
    axes, _, _ = nominal_dynamics(model, q_nominal, levels)
    sets = tuple(set_task_dynamics(model, q_nominal, st) for st in set_tasks)
    per_level = [tpik_axis_gains(ax) for ax in axes]
    return MappedGains(
        levels=tuple(axes), set_tasks=sets,
        tpik_gains=tuple(g for g, _ in per_level), tpik_set_gains=tuple(float(tpik_axis_gains(s)[0][0]) for s in sets),
        velocity_gain=float(per_level[0][1].min()), velocity_bandwidths=np.concatenate([b for _, b in per_level]),
        osf_inertias=tuple(ax.inertia.copy() for ax in axes),
        osf_dampings=tuple(ax.damping + ax.model_damping for ax in axes),
        osf_set_inertias=tuple(float(s.inertia[0]) for s in sets),
        osf_set_dampings=tuple(float(s.damping[0] + s.model_damping[0]) for s in sets),
    )


def tpik_levels(levels: Sequence[Level], mapped: MappedGains) -> list[TPIKLevel]:
    """The TPIK levels of the same tasks with the mapped CLIK gains."""
    return [TPIKLevel(lv.task, g) for lv, g in zip(levels, mapped.tpik_gains)]


def osf_levels(levels: Sequence[Level], mapped: MappedGains, natural: bool = False) -> list[OSFLevel]:
    """The OSF levels of the same tasks: K unchanged, D + δ, and the nominal inertia (``natural``: none, so
    Λ_d = Λ_i and D as given: the OSF law without shaping)."""
    if natural:
        return [OSFLevel(lv.task, lv.stiffness, lv.damping, None) for lv in levels]
    return [OSFLevel(lv.task, lv.stiffness, d, inertia) for lv, d, inertia in
            zip(levels, mapped.osf_dampings, mapped.osf_inertias)]


def osf_set_tasks(set_tasks: Sequence[SetBasedTask], mapped: MappedGains, natural: bool = False) -> list:
    """The set tasks with the OSF's damping D + δ (unchanged with ``natural``)."""
    if natural:
        return list(set_tasks)
    return [replace(st, damping=d) for st, d in zip(set_tasks, mapped.osf_set_dampings)]
