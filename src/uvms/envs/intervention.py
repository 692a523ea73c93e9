"""The intervention environment: an agent on top of the intervention scenario's compliance.

The action is a twist offset of the tool's reference (the tool's frame, bounded by ``max_offset`` = [m/s ×3,
rad/s ×3]), added to the velocity reference of its pose task. In pose mode the task's damping turns it into a
force D·a, which its stiffness balances at an offset K⁻¹D·a: the agent shifts the tool without moving the
scenario's reference. With zero actions the episode is the scenario's run.

Observation (float64): the tool's position [m] and attitude error [deg] against its standoff pose, the tip's
distance to the handle's face (axial, radial) [m], the handle's force and its error against K_c δ [N], the base
position [m] and roll, pitch, yaw [rad], the joint angles [rad], ζ (nv), and per limit task θ − θ_min, θ_max − θ
[rad] and its activity. Reward per step: during the approach −(tool position error), during the push
−|F − K_c δ|/(K_c δ); minus ``action_cost`` ‖a/max_offset‖²; −10 on a failure or a collision (the hull touching
anything but the handle), +10 once pushed (the mission's event, which ends the episode).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from uvms.control import TaskReference
from uvms.envs.scenario import ScenarioEnv
from uvms.spatial import quat_to_rotation, rotation_to_rpy


class InterventionEnv(ScenarioEnv):
    """The intervention scenario with a tool-twist offset as the action (module docstring)."""

    default_file = "intervention.toml"

    def __init__(self, config=None, *, overrides: list[str] | None = None, control_periods: int = 10,
                 max_offset=(0.02, 0.02, 0.02, 0.05, 0.05, 0.05), action_cost: float = 0.01):
        super().__init__(config, overrides=overrides, control_periods=control_periods)
        self.max_offset = np.asarray(max_offset, dtype=float)
        if self.max_offset.shape != (6,) or not np.all(self.max_offset > 0.0):
            raise ValueError(f"max_offset must be 6 positive bounds, got {max_offset!r}")
        self.action_cost = float(action_cost)
        self.action_space = spaces.Box(-self.max_offset, self.max_offset, dtype=np.float64)
        s = self.scenario
        dim = 6 + 6 + s.plant.n_joints + s.plant.nv + 3 * len(s.set_tasks)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float64)

    def apply_action(self, action):
        self.sim.mission.references["tool"] = TaskReference(self.scenario.T_standoff, np.array(action, dtype=float),
                                                            np.zeros(6))
        self.sim.mission_changed()

    def intended_bodies(self) -> tuple[str, ...]:
        return ("handle",)

    def observe(self) -> np.ndarray:
        s, sim = self.scenario, self.sim
        q, zeta = sim.state.q, sim.state.zeta
        row = self.last_row()
        columns = ("tool_position_error_m", "tool_attitude_error_deg", "probe_axial_m", "probe_radial_m",
                   "handle_contact_force_N", "latch_force_error_N")
        tool = [row.get(c, math.nan) for c in columns] if row else [math.nan] * len(columns)
        limits = []
        for j, st in enumerate(s.set_tasks):
            theta = q[7 + j]
            limits += [theta - st.lower, st.upper - theta, row.get(f"{st.name}_task_active", 0.0)]
        rpy = rotation_to_rpy(quat_to_rotation(q[3:7]))
        return np.nan_to_num(np.concatenate([tool, q[0:3], rpy, q[7:], zeta, limits]).astype(np.float64))

    def reward(self, action) -> float:
        row = self.last_row()
        mission = self.sim.mission
        if mission.phase == "push":
            r = -row.get("latch_force_error_N", math.nan) / self.scenario.push_force_reference_N
        else:
            r = -row.get("tool_position_error_m", math.nan)
        r -= self.action_cost * float(np.sum((action / self.max_offset) ** 2))
        if self.failure is not None or self.collided() or not math.isfinite(r):
            return -10.0
        return r + (10.0 if self.sim.run.event else 0.0)
