"""The Gymnasium environment over the intervention scenario (the BlueROV2 Heavy with its Alpha 5): conformance,
that zero actions are the scenario's own run, and that the offset moves the tool."""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import uvms.envs  # noqa: F401  (registers uvms/Intervention-v0)
from uvms.envs import InterventionEnv
from uvms.scenarios import load_scenario, packaged_path, simulate


def test_make_and_check_env():
    env = gymnasium.make("uvms/Intervention-v0")
    assert isinstance(env.unwrapped, InterventionEnv)
    check_env(env.unwrapped, skip_render_check=True)


def test_zero_actions_step_the_scenario_itself_to_the_push():
    env = InterventionEnv()
    env.reset(seed=0)
    terminated = truncated = False
    rewards = []
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(np.zeros(6))
        rewards.append(reward)
    assert terminated and info["event"] and info["failure"] is None
    assert rewards[-1] > 5.0  # the push's bonus
    reference = simulate(load_scenario(packaged_path("intervention.toml"))).trajectory.array()
    np.testing.assert_array_equal(env.sim.trajectory.array(), reference)


def test_the_offset_moves_the_tool():
    still, pushed = InterventionEnv(overrides=["simulation.duration_s=1"]), \
        InterventionEnv(overrides=["simulation.duration_s=1"])
    for env in (still, pushed):
        env.reset(seed=0)
    for _ in range(10):
        still.step(np.zeros(6))
        pushed.step(np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0]))
    a, b = still.sim.trajectory, pushed.sim.trajectory
    assert abs(b["tool_y_m"][-1] - a["tool_y_m"][-1]) > 1e-4
