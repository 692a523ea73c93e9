"""A Gymnasium environment over a scenario's closed loop, and the docking environment.

:class:`ScenarioEnv` builds a scenario once and steps its :class:`~uvms.sim.engine.Simulation`:
``control_periods`` control periods per environment step, compiled whenever nothing needs a decision. A
subclass says what the agent does (:meth:`apply_action`: it changes the mission's references), sees
(:meth:`observe`) and is rewarded for (:meth:`reward`), and when an episode ends. Everything else — sensors,
controller, allocation, plant, logging, divergence checks — is the scenario's, unchanged.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uvms.control import TaskReference
from uvms.errors import UVMSError
from uvms.scenarios import build, load_scenario, packaged_path
from uvms.sim.engine import Simulation
from uvms.spatial import quat_to_rotation, rotation_to_rpy


class ScenarioEnv(gym.Env):
    """A scenario as an environment; subclasses define the action, the observation and the reward.

    ``config`` is a scenario config (default: the subclass's :attr:`default_file`), ``overrides`` ``KEY=VALUE``
    items applied to it, ``control_periods`` the control periods per step. The episode ends (terminated) when the
    mission's event holds or the run fails (a lost marker, divergence, a singular hierarchy), and is truncated at
    the scenario's duration.
    """

    metadata = {"render_modes": []}
    default_file = "docking.toml"

    def __init__(self, config=None, *, overrides: list[str] | None = None, control_periods: int = 10):
        super().__init__()
        if config is None:
            config = load_scenario(packaged_path(self.default_file), overrides)
        elif overrides:
            raise ValueError("pass overrides with the default config only; apply them to your config yourself")
        if control_periods < 1:
            raise ValueError(f"control_periods must be >= 1, got {control_periods}")
        self.scenario = build(config)
        self.sim: Simulation = self.scenario.simulation()
        self.control_periods = int(control_periods)
        self.max_steps = int(math.ceil(round(self.scenario.duration_s / self.sim.period_s) / self.control_periods))
        self.failure: str | None = None
        self._steps = 0

    # --- what a subclass defines -------------------------------------------------------------------------------
    def apply_action(self, action: np.ndarray) -> None:
        raise NotImplementedError

    def observe(self) -> np.ndarray:
        raise NotImplementedError

    def reward(self, action: np.ndarray) -> float:
        raise NotImplementedError

    def initial_state(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(q0, ζ0) of an episode (default: the scenario's)."""
        return self.scenario.q0.copy(), self.scenario.zeta0.copy()

    # --- the Gymnasium interface -------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.sim.q0, self.sim.zeta0 = self.initial_state(self.np_random)
        self.sim.reset()
        self.apply_action(np.zeros(self.action_space.shape))
        self.failure = None
        self._steps = 0
        return self.observe(), self.info()

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=float), self.action_space.low, self.action_space.high)
        self.apply_action(action)
        ended = False
        try:
            ended = self.sim.run_periods(self.control_periods)
        except UVMSError as exc:
            self.failure = f"{type(exc).__name__}: {exc}"
        self._steps += 1
        terminated = ended or self.failure is not None or self.collided()
        truncated = not terminated and self._steps >= self.max_steps
        return self.observe(), float(self.reward(action)), terminated, truncated, self.info()

    def intended_bodies(self) -> tuple[str, ...]:
        """The environment bodies the mission means to touch (default: none)."""
        return ()

    def collided(self) -> bool:
        """The hull touched an environment body other than the :meth:`intended_bodies`: some vehicle shape's
        clearance to it fell below zero."""
        intended = self.intended_bodies()
        acc = self.sim.state.plant.acc
        return any(acc[j, 0] < 0.0 for j, name in enumerate(self.sim.plant.body_names) if name not in intended)

    def info(self) -> dict:
        return {"t_s": self.sim.k * self.sim.period_s, "event": self.sim.run.event, "failure": self.failure}

    def last_row(self) -> dict:
        """The last logged period by column name (empty before the first step)."""
        row = self.sim.trajectory.last()
        return {} if row is None else dict(zip(self.sim.columns, row))


class DockingEnv(ScenarioEnv):
    """Docking with an agent on top of IBVS: the action is a camera twist offset (camera frame, bounded by
    ``max_offset`` = [m/s ×3, rad/s ×3]) added to the IBVS velocity reference of the camera task.

    Observation (float64): feature error p − p* (2N), base position [m] and roll, pitch, yaw [rad], joint angles
    [rad], ζ (nv), and per set task σ − σ_min [m], σ̇ [m/s] and its activity. Reward per step: −‖p − p*‖ −
    ``action_cost`` ‖a/max_offset‖² − 10 on a failure or a collision, +10 once docked. Episodes start from the
    scenario's initial pose, the base position spread uniformly by ``start_spread_m`` with the reset seed; the
    docking criteria held for ``simulation.settle_time_s`` end them (the mission's event).
    """

    default_file = "docking.toml"

    def __init__(self, config=None, *, overrides: list[str] | None = None, control_periods: int = 10,
                 max_offset=(0.05, 0.05, 0.05, 0.05, 0.05, 0.05), action_cost: float = 0.01,
                 start_spread_m: float = 0.05):
        if config is None:  # an episode ends once docked (the mission watches its event)
            overrides = ["simulation.stop_when_docked=true", *(overrides or [])]
        elif not config.simulation.stop_when_docked:
            config = config.model_copy(update={"simulation": config.simulation.model_copy(
                update={"stop_when_docked": True})})
        super().__init__(config, overrides=overrides, control_periods=control_periods)
        self.max_offset = np.asarray(max_offset, dtype=float)
        if self.max_offset.shape != (6,) or not np.all(self.max_offset > 0.0):
            raise ValueError(f"max_offset must be 6 positive bounds, got {max_offset!r}")
        self.action_cost = float(action_cost)
        self.start_spread_m = float(start_spread_m)
        self.action_space = spaces.Box(-self.max_offset, self.max_offset, dtype=np.float64)
        n_features = len(self.scenario.p_star)
        self._set_tasks = self.sim.controller.set_task_names
        dim = n_features + 6 + self.scenario.plant.n_joints + self.scenario.plant.nv + 3 * len(self._set_tasks)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float64)

    def initial_state(self, rng):
        q0, zeta0 = super().initial_state(rng)
        q0[0:3] += rng.uniform(-self.start_spread_m, self.start_spread_m, 3)
        return q0, zeta0

    def apply_action(self, action):
        self.sim.mission.references["camera"] = TaskReference(velocity=np.array(action, dtype=float))
        self.sim.mission_changed()

    def observe(self) -> np.ndarray:
        s, sim = self.scenario, self.sim
        q, zeta = sim.state.q, sim.state.zeta
        row = self.last_row()
        n_markers = len(s.p_star) // 2
        if row:
            p = np.array([row[f"feature_{a}_{i + 1}"] for i in range(n_markers) for a in "uv"])
            rpy = [row["base_roll_rad"], row["base_pitch_rad"], row["base_yaw_rad"]]
        else:  # before the first period: what the camera sees now (noise-free)
            p = sim.camera.features_at(q)
            rpy = rotation_to_rpy(quat_to_rotation(q[3:7]))
        sets = []
        for st in s.controller.set_tasks:
            name = st.name
            sigma, J, _ = st.task.kinematics(s.control_model, q, zeta)
            sets += [float(sigma[0]) - st.lower, float(J[0] @ zeta), row.get(f"{name}_task_active", 0.0)]
        return np.concatenate([p - s.p_star, q[0:3], rpy, q[7:], zeta, sets]).astype(np.float64)

    def intended_bodies(self) -> tuple[str, ...]:
        """The station and its receptacle in an insertion."""
        return ("station", "receptacle") if self.scenario.config.insertion.enabled else ()

    def reward(self, action) -> float:
        row = self.last_row()
        error = row.get("feature_error_norm", math.nan)
        r = -error - self.action_cost * float(np.sum((action / self.max_offset) ** 2))
        if self.failure is not None or self.collided() or not math.isfinite(r):
            return -10.0
        return r + (10.0 if self.sim.run.event else 0.0)
