"""The joint task over any subset of joints (the paper's x_θ and its reduced form θ_a, eqs. 26-27)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uvms.control.tasks.base import Task


@dataclass(eq=False)
class JointTask(Task):
    """x_θ = θ[joints]: J = [0, S] with the selection S (constant, J̇ = 0); reference θ_C given per joint.

    ``joints`` are 0-based joint indices in the vehicle's order.
    """

    quantity = ("angle", "rad")  # a one-joint set task logs its angle (a joint-limit task)
    name: str = "joints"
    joints: tuple[int, ...] = ()
    n_joints: int = 8
    _J: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.joints = tuple(int(j) for j in self.joints) if self.joints else tuple(range(self.n_joints))
        if len(set(self.joints)) != len(self.joints) or not all(0 <= j < self.n_joints for j in self.joints):
            raise ValueError(f"joints must be distinct indices in [0, {self.n_joints}), got {self.joints}")
        nv = 6 + self.n_joints
        J = np.zeros((len(self.joints), nv))
        for row, j in enumerate(self.joints):
            J[row, 6 + j] = 1.0
        J.setflags(write=False)
        self._J = J

    @property
    def dim(self) -> int:
        return len(self.joints)

    def without(self, joint: int) -> "JointTask":
        """The same task with one joint left out (eq. 27)."""
        return JointTask(name=self.name, joints=tuple(j for j in self.joints if j != joint), n_joints=self.n_joints)

    def value(self, model, q):
        return np.asarray(q)[7 + np.array(self.joints)]

    def jacobian(self, model, q):
        return self._J

    def compiled(self, model):
        from uvms.control.compiled import JOINTS

        return JOINTS, list(self.joints), []

    def jdot_zeta(self, model, q, zeta):
        return np.zeros(self.dim)

    def select(self, full_joint_vector) -> np.ndarray:
        """The entries of a full joint vector (length n_joints) that this task controls."""
        return np.asarray(full_joint_vector, dtype=float)[np.array(self.joints)]
