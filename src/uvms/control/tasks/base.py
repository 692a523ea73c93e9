"""The task interface: a name, a dimension, a value, an error, a Jacobian and J̇ζ.

A task maps the configuration to x = f(ξ) ∈ R^m with ẋ = J(ξ)ζ and ẍ = Jζ̇ + J̇ζ (the paper's eqs. 5-7,
with J built directly in ζ, docs/controller.md §1). Task names key the log channels.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from uvms.model.vehicle import VehicleModel


@dataclass(frozen=True)
class TaskReference:
    """Desired task trajectory at one instant: x^d (None: no position error, K must be 0), ẋ^d, ẍ^d."""

    position: np.ndarray | None = None
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None


@dataclass(eq=False)
class Task(ABC):
    """Base class of every task. Subclasses set ``name`` and ``dim`` and implement the kinematics."""

    name: str = field(default="task")
    quantity: ClassVar[tuple[str, str]] = ("value", "")  # what a scalar task's value is, and its unit (log names)

    @property
    @abstractmethod
    def dim(self) -> int:
        """Task dimension m."""

    @abstractmethod
    def value(self, model: VehicleModel, q: np.ndarray) -> np.ndarray:
        """x = f(ξ) (for tasks whose value lives on a manifold: a local coordinate, see the subclass)."""

    @abstractmethod
    def jacobian(self, model: VehicleModel, q: np.ndarray) -> np.ndarray:
        """J (m × nv) with ẋ = J ζ."""

    @abstractmethod
    def jdot_zeta(self, model: VehicleModel, q: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        """J̇ζ (m): the task acceleration at ζ̇ = 0."""

    def kinematics(self, model: VehicleModel, q: np.ndarray, zeta: np.ndarray):
        """(x, J, J̇ζ) at once; subclasses override it when one pass is cheaper than three."""
        return self.value(model, q), self.jacobian(model, q), self.jdot_zeta(model, q, zeta)

    def compiled(self, model: VehicleModel):
        """(kind, ints, floats) of this task for :mod:`uvms.control.compiled`, or None (the default) when the task
        has no compiled form; a hierarchy with such a task runs the (slower) Python path."""
        return None

    def error(self, model: VehicleModel, q: np.ndarray, reference: TaskReference | None) -> np.ndarray:
        """x̃ = x − x^d (docs/controller.md §3: this sign, or −K x̃ destabilizes); zero without a position reference."""
        if reference is None or reference.position is None:
            return np.zeros(self.dim)
        return self.value(model, q) - np.asarray(reference.position, dtype=float)

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({params})"


class ScalarDistanceTask(Task):
    """A one-dimensional task whose one pass :meth:`kinematics` gives (σ, J, J̇ζ) together (a distance); the
    value, the Jacobian and J̇ζ are read from it."""

    @property
    def dim(self) -> int:
        return 1

    @abstractmethod
    def kinematics(self, model: VehicleModel, q: np.ndarray, zeta: np.ndarray):
        """(x (1,), J (1 × nv), J̇ζ (1,)) in one pass."""

    def value(self, model, q):
        return self.kinematics(model, q, np.zeros(model.nv))[0]

    def jacobian(self, model, q):
        return self.kinematics(model, q, np.zeros(model.nv))[1]

    def jdot_zeta(self, model, q, zeta):
        return self.kinematics(model, q, zeta)[2]

