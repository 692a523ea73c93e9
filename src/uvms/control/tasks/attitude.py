"""The vehicle's roll and pitch as a task: an intervention vehicle keeps its attitude level while its arm works
(docs/controller.md §1 lists the tasks)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvms.control.tasks.base import Task
from uvms.spatial import quat_to_rotation, rotation_to_rpy


@dataclass(eq=False)
class RollPitchTask(Task):
    """x = (φ, θ), the base's roll and pitch (ZYX Euler angles, NED/FRD), with ẋ = J ζ through the Euler-rate
    map of the body angular velocity ω (the base twist's ζ[3:6]):

        φ̇ = ω_x + sφ tθ ω_y + cφ tθ ω_z,      θ̇ = cφ ω_y − sφ ω_z,

    and J̇ζ from differentiating these rows along ζ. Singular at θ = ±90°, where the yaw and the roll are one
    axis; a level-keeping task never goes there. The compiled form is ``ROLL_PITCH`` (:mod:`uvms.control.
    program`), the same rows (:func:`uvms.control.compiled.roll_pitch_rows`)."""

    name: str = "attitude"

    @property
    def dim(self) -> int:
        return 2

    def value(self, model, q):
        return rotation_to_rpy(quat_to_rotation(np.asarray(q)[3:7]))[:2].copy()

    def jacobian(self, model, q):
        return self._rows(model, q, np.zeros(model.nv))[0]

    def jdot_zeta(self, model, q, zeta):
        _, A_dot = self._rows(model, q, zeta)
        return A_dot @ np.asarray(zeta, dtype=float)

    def _rows(self, model, q, zeta):
        roll, pitch, _ = rotation_to_rpy(quat_to_rotation(np.asarray(q)[3:7]))
        sf, cf, tt, ct = math.sin(roll), math.cos(roll), math.tan(pitch), math.cos(pitch)
        w0, w1, w2 = (float(w) for w in np.asarray(zeta)[3:6])
        roll_rate = w0 + sf * tt * w1 + cf * tt * w2
        pitch_rate = cf * w1 - sf * w2
        sec2 = 1.0 / (ct * ct)
        A = np.zeros((2, model.nv))
        A_dot = np.zeros((2, model.nv))
        A[0, 3:6] = 1.0, sf * tt, cf * tt
        A[1, 4:6] = cf, -sf
        A_dot[0, 4:6] = cf * tt * roll_rate + sf * sec2 * pitch_rate, -sf * tt * roll_rate + cf * sec2 * pitch_rate
        A_dot[1, 4:6] = -sf * roll_rate, -cf * roll_rate
        return A, A_dot

    def compiled(self, model):
        from uvms.control.program import ROLL_PITCH

        return ROLL_PITCH, [], []
