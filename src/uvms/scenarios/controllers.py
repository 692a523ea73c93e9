"""``controller.kind``: the compliance controller or one of its baselines, from the same levels and set tasks.

A scenario describes its hierarchy once, as the compliance controller's levels (K_i, D_i) and set tasks;
:func:`make_controller` builds the controller of the configured kind from them:

* ``"compliance"`` — the hierarchical compliance controller (the paper's; the default, unchanged);
* ``"tpik"`` — kinematic set-based task priority with a computed-torque velocity loop (:mod:`uvms.control.tpik`);
* ``"osf"`` — the hierarchical operational space formulation (:mod:`uvms.control.osf`).

The baselines' gains come from the compliance gains by :func:`uvms.control.gains.map_gains` at the nominal
configuration (the scenario's start with the joints at θ_C): the same natural frequency and damping ratio per
task axis there, in the same physical units. ``[controller.tpik]`` and ``[controller.osf]`` hold what has no
counterpart.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from uvms.configfile import Positive
from uvms.configfile import Section as _Section
from uvms.control.controller import HierarchicalComplianceController, Level
from uvms.control.gains import map_gains, osf_levels, osf_set_tasks, tpik_levels
from uvms.control.osf import OperationalSpaceController, SetBasedOSF
from uvms.control.setbased import SetBasedController, SetBasedTask
from uvms.control.tpik import SetBasedTPIK, TaskPriorityIK
from uvms.errors import ConfigError
from uvms.model.vehicle import VehicleModel

ControllerKind = Literal["compliance", "tpik", "osf"]


class TPIKSection(_Section):
    singular_region: Positive = 0.01  # ε: below this σ_min(J_i) the pseudo-inverse is damped
    max_damping: Positive = 0.05  # λ_max of the damped pseudo-inverse
    velocity_gain_per_s: Positive | None = None  # k of K_v = k I; omitted: mapped from the compliance gains


class OSFSection(_Section):
    desired_inertia: Literal["nominal", "natural"] = "nominal"  # Λ_d: the nominal natural inertia, or Λ_i itself


class ControllerChoice(_Section):
    """The keys of a scenario's ``[controller]`` that choose its kind, and each baseline's own table (every
    scenario's controller section has them)."""

    kind: ControllerKind = "compliance"  # or a baseline, gains mapped from the compliance gains: "tpik", "osf"
    tpik: TPIKSection = TPIKSection()
    osf: OSFSection = OSFSection()


def nominal_configuration(q0, theta_C) -> np.ndarray:
    """The configuration at which the gains are mapped: the start with the joints at θ_C."""
    q = np.array(q0, dtype=float)
    q[7:] = theta_C
    return q


def make_controller(choice: ControllerChoice, model: VehicleModel, levels: Sequence[Level],
                    set_tasks: Sequence[SetBasedTask], q_nominal, set_based: bool = True, **options):
    """The controller of ``choice.kind`` (a scenario's ``[controller]`` section, or a :class:`ControllerChoice`)
    for the compliance ``levels`` and ``set_tasks`` (gains mapped at ``q_nominal``). With ``set_based`` it is the
    set-based form (:class:`~uvms.control.SetBasedController` or a subclass; ``options`` are its policy, θ_δ,
    bounds...), else the plain hierarchy (no set tasks; ``options`` may give ``singular_value_bound``)."""
    kind, tpik, osf = choice.kind, choice.tpik, choice.osf
    if kind != "compliance" and options.pop("observer", None) is not None:
        raise ConfigError("controller.disturbance_observer", f"the {kind!r} baseline takes no estimate of τ_ext",
                          'false, or controller.kind = "compliance"')
    if kind == "compliance":
        if set_based:
            return SetBasedController(model, levels, set_tasks, **options)
        return HierarchicalComplianceController(model, levels, **options)
    mapped = map_gains(model, q_nominal, levels, set_tasks)
    if kind == "tpik":
        K_v = mapped.velocity_gain if tpik.velocity_gain_per_s is None else tpik.velocity_gain_per_s
        common = dict(velocity_gain=K_v, singular_region=tpik.singular_region, max_damping=tpik.max_damping)
        if set_based:
            return SetBasedTPIK(model, tpik_levels(levels, mapped), set_tasks, set_task_gains=mapped.tpik_set_gains,
                                **common, **options)
        return TaskPriorityIK(model, tpik_levels(levels, mapped), **common, **options)
    if kind == "osf":
        natural = osf.desired_inertia == "natural"
        osf_lv = osf_levels(levels, mapped, natural)
        if set_based:
            return SetBasedOSF(model, osf_lv, osf_set_tasks(set_tasks, mapped, natural),
                               set_task_inertias=() if natural else mapped.osf_set_inertias, **options)
        return OperationalSpaceController(model, osf_lv, **options)
    raise ValueError(f"unknown controller kind {kind!r}")
