"""The Gymnasium environment over the docking scenario: conformance, determinism, and that it is the scenario's
own loop (no loop of its own)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uvms.envs  # noqa: F401  (registers uvms/Docking-v0)
from uvms.envs import DockingEnv
from uvms.scenarios import load_scenario, simulate


def test_make_and_check_env():
    env = gymnasium.make("uvms/Docking-v0")
    assert isinstance(env.unwrapped, DockingEnv)
    check_env(env.unwrapped, skip_render_check=True)


def rollout(seed: int, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    env = gymnasium.make("uvms/Docking-v0")
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    observations, rewards = [obs], []
    for _ in range(n):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        assert not (terminated or truncated)
    return np.array(observations), np.array(rewards)


def test_a_seeded_rollout_of_200_steps_repeats_bit_for_bit():
    (a, ra), (b, rb) = rollout(7), rollout(7)
    assert a.shape == (201, gymnasium.make("uvms/Docking-v0").observation_space.shape[0])
    assert np.array_equal(a, b) and np.array_equal(ra, rb)
    c, _ = rollout(8, n=5)
    assert not np.array_equal(a[:6], c)  # another seed, another start


def test_zero_actions_step_the_scenario_itself():
    """With zero offsets and no start spread the environment's steps are the scenario's run, row for row."""
    env = DockingEnv(overrides=["simulation.duration_s=3"], start_spread_m=0.0)
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.zeros(6))
    reference = simulate(load_scenario(overrides=["simulation.duration_s=3"])).trajectory.array()
    np.testing.assert_array_equal(env.sim.trajectory.array(), reference)


def test_the_offset_moves_the_camera_and_the_episode_truncates_at_the_duration():
    env = DockingEnv(overrides=["simulation.duration_s=1", "obstacle.enabled=false"], start_spread_m=0.0)
    env.reset(seed=0)
    for step in range(10):
        _, reward, terminated, truncated, info = env.step(np.array([0.05, 0, 0, 0, 0, 0]))
        assert reward < 0.0 and not terminated
    assert truncated and info["t_s"] == pytest.approx(1.0)
    ibvs = env.sim.trajectory["ibvs_vx_m_s"]
    assert np.all(np.isfinite(ibvs))


def test_bad_environment_parameters_are_errors():
    with pytest.raises(ValueError, match="control_periods"):
        DockingEnv(control_periods=0)
    with pytest.raises(ValueError, match="max_offset"):
        DockingEnv(max_offset=(0.1,))


def episode(env, seed: int, max_steps: int = 10_000) -> tuple[np.ndarray, np.ndarray, dict]:
    """A zero-action episode from ``env.reset(seed)`` to its end: the log, the rewards and the last info."""
    env.reset(seed=seed)
    rewards, info = [], {}
    for _ in range(max_steps):
        _, reward, terminated, truncated, info = env.step(np.zeros(6))
        rewards.append(reward)
        if terminated or truncated:
            break
    return env.sim.trajectory.array(), np.array(rewards), info


@pytest.mark.parametrize("name", ["docking", "docking-current", "docking-insertion", "docking-safety"])
def test_episodes_with_the_same_seed_repeat_bit_for_bit_on_every_docking_scenario(name):
    """The whole loop state is reset between episodes: the mission's phase (the insertion's after the latch),
    the parts a mission swapped, the filters, the set-based mode, the counters and the random streams. The
    first episode runs to the mission's event (through the insertion where the scenario has one), so the second
    starts from an engine that has been through every phase."""
    env = DockingEnv(load_scenario(name, ["simulation.duration_s=60"]))
    first, rewards, info = episode(env, seed=5)
    assert info["failure"] is None and len(rewards) > 100, info
    again, rewards_again, _ = episode(env, seed=5)
    assert first.shape == again.shape and np.array_equal(first, again, equal_nan=True)
    assert np.array_equal(rewards, rewards_again)
