"""The Gymnasium binding against independent facts: gymnasium's own checker, the SPEC
reference return, the crate stepped from Rust, and SyncVectorEnv of the scalar env."""
import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import auvtrack
from auvtrack import _core

# SPEC §1: from the evaluation start, noise off, 200 PD steps return this at kappa 0.5.
SPEC_PD_RETURN = -15.6384036923


def test_gymnasiums_checker_passes():
    check_env(auvtrack.TrackingEnv(p=0.25, seed=3), skip_render_check=False)
    check_env(gym.make("auvtrack/REMUSTracking-v0", p=0.5, render_mode="rgb_array").unwrapped)


def test_pd_from_the_evaluation_start_returns_the_spec_reference():
    env = auvtrack.TrackingEnv(p=0.0, **{"env.sigma_obs": 0.0})
    obs, _ = env.reset(seed=0, options={"start": "test", "kappa": 0.5})
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(auvtrack.pd_action(obs))
        total += reward
        steps += 1
        assert not terminated
        if truncated:
            break
    assert steps == 200
    assert abs(total - SPEC_PD_RETURN) < 5e-11, total
    # The reward is the SPEC sum of its terms at kappa 0.5 (rho1 = 1, rho2 = rho3 = 0.5).
    assert set(info) >= {"eta", "position_term", "speed_term", "action_term", "auv_position", "target_position"}


def test_a_seeded_random_episode_equals_the_crate_stepped_from_rust():
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1.2, 1.2, size=(200, 2))  # some outside [-1, 1]: both clip
    overrides = json.dumps({"env.p": 0.5})
    want_obs, want_rewards = _core.rollout(overrides, 11, "train", 0.3, actions)
    env = auvtrack.TrackingEnv(p=0.5)
    obs, _ = env.reset(seed=11, options={"kappa": 0.3})
    assert np.array_equal(obs, want_obs[0])
    for t, a in enumerate(actions):
        obs, reward, _, truncated, _ = env.step(a)
        assert np.array_equal(obs, want_obs[t + 1]), t
        assert reward == want_rewards[t], t
        assert truncated == (t == 199)


def test_the_vector_env_equals_sync_vector_env_of_the_scalar_env():
    n, seed = 4, 100
    vec = auvtrack.VectorTrackingEnv(n, p=0.25)
    sync = gym.vector.SyncVectorEnv([lambda: auvtrack.TrackingEnv(p=0.25) for _ in range(n)])
    a, _ = vec.reset(seed=seed)
    b, _ = sync.reset(seed=seed)
    assert np.array_equal(a, b)
    rng = np.random.default_rng(0)
    for t in range(450):  # across two autoresets (after steps 200 and 401)
        actions = rng.uniform(-1, 1, size=(n, 2))
        va = vec.step(actions)
        sa = sync.step(actions)
        for x, y in zip(va[:4], sa[:4]):
            assert np.array_equal(np.asarray(x), np.asarray(y)), t
    assert vec.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]


def test_bad_overrides_and_options_raise_value_errors_naming_the_key():
    with pytest.raises(ValueError, match="env.sigma"):
        auvtrack.TrackingEnv(**{"env.sigma": 1.0})
    with pytest.raises(ValueError, match="env.sigma_obs"):
        auvtrack.TrackingEnv(**{"env.sigma_obs": -1.0})
    with pytest.raises(ValueError, match="env.include_heave_uw.*boolean"):
        auvtrack.TrackingEnv(**{"env.include_heave_uw": 3})
    with pytest.raises(ValueError, match="env.p"):
        auvtrack.TrackingEnv(p=1.5)
    env = auvtrack.TrackingEnv(**{"env.sigma_obs": 0.0, "env.include_heave_uw": False})
    assert env.config["env"]["sigma_obs"] == 0.0 and env.config["env"]["include_heave_uw"] is False
    with pytest.raises(ValueError, match="start"):
        env.reset(seed=0, options={"start": "middle"})
    with pytest.raises(ValueError, match="unknown"):
        env.reset(seed=0, options={"kapa": 0.1})


def test_episodes_end_by_a_time_limit_only():
    env = gym.make("auvtrack/REMUSTracking-v0")
    env.reset(seed=0)
    for t in range(200):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        assert truncated == (t == 199)


def test_the_reward_readings_are_overrides_priced_as_computed_by_hand():
    # One step from rest at eta_0 = (0.6, 0.8) with a = (0.3, 0.4) along it: the AUV moves
    # 100 a dt^2 / 66.01 = (30, 40) / 6601 m, so |eta_1| = 6551/6601 m and |d eta|/dt = 500/6601.
    settings = {"env.sigma_obs": 0.0, "env.eval_start": [0.6, 0.8], "env.reward.position": "norm"}
    env = auvtrack.TrackingEnv(**settings)
    assert env.config["env"]["reward"] == {"position": "norm", "speed": "norm", "action": "squared"}
    env.reset(seed=0, options={"start": "test", "kappa": 0.5})
    _, reward, _, _, info = env.step(np.array([0.3, 0.4]))
    distance, speed = 6551 / 6601, 500 / 6601
    assert info["position_term"] == pytest.approx(distance, abs=1e-12)
    assert reward == pytest.approx(-0.5 * 2 * distance - 0.5 * (speed + 0.25), abs=1e-12)
    with pytest.raises(ValueError, match="env.reward.speed.*squared"):
        auvtrack.TrackingEnv(**{"env.reward.speed": "abs"})
