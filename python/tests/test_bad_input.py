"""Bad arguments to the binding raise ValueError naming the argument, and leave the
environment as it was: a table per kind of input (constructor, reset, step)."""
import numpy as np
import pytest

import auvtrack

NAN, INF = float("nan"), float("inf")

CONSTRUCTOR = [
    ({"p": NAN}, "p: nan"),
    ({"p": INF}, "p: inf"),
    ({"p": "high"}, "p: 'high'"),
    ({"p": None}, "p: None"),
    ({"p": -0.1}, "env.p"),
    ({"kappa": 5.0}, "kappa"),
    ({"kappa": NAN}, "kappa"),
    ({"seed": -1}, "seed: -1"),
    ({"seed": 1.5}, "seed: 1.5"),
    ({"render_mode": "human"}, "render_mode"),
    ({"env.sigma_obs": NAN}, "env.sigma_obs.*finite"),
    ({"env.sigma_obs": np.float64(INF)}, "env.sigma_obs.*finite"),
    ({"eval.p": [0.0, NAN]}, "eval.p.*finite"),
    ({"env.sigma_obs": object()}, "env.sigma_obs"),
    ({"env.sigma_obs": "x"}, "env.sigma_obs"),
    ({"agent.batch_size": -3}, "agent.batch_size"),
    ({"env.nosuch": 1}, "env.nosuch"),
]


@pytest.mark.parametrize("kwargs,match", CONSTRUCTOR)
def test_the_constructor_names_a_bad_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        auvtrack.TrackingEnv(**kwargs)


def test_numpy_values_are_accepted_as_their_python_values():
    env = auvtrack.TrackingEnv(p=np.float32(0.25), **{"env.sigma_obs": np.float64(0.0), "eval.p": np.array([0.5])})
    assert env.config["env"]["p"] == 0.25 and env.config["eval"]["p"] == [0.5]


RESET = [
    ({"options": {"kappa": 5.0}}, "kappa: 5.0"),
    ({"options": {"kappa": -0.1}}, "kappa"),
    ({"options": {"kappa": NAN}}, "kappa"),
    ({"options": {"kappa": "half"}}, "kappa: 'half'"),
    ({"options": {"start": "middle"}}, "start: 'middle'"),
    ({"options": {"kapa": 0.1}}, r"unknown \['kapa'\]"),
    ({"seed": -5}, "seed: -5"),
    ({"seed": "x"}, "seed: 'x'"),
]


@pytest.mark.parametrize("kwargs,match", RESET)
def test_reset_names_a_bad_argument_and_the_episode_goes_on(kwargs, match):
    env = auvtrack.TrackingEnv(p=0.5, seed=1)
    twin = auvtrack.TrackingEnv(p=0.5, seed=1)
    env.reset()
    twin.reset()
    with pytest.raises(ValueError, match=match):
        env.reset(**kwargs)
    a = np.array([0.3, -0.2])
    assert np.array_equal(env.step(a)[0], twin.step(a)[0])


STEP = [
    ([NAN, 0.0], "action: \\[NaN, 0\\]"),
    ([0.0, INF], "action: \\[0, inf\\]"),
    ([0.1, 0.2, 0.3], r"action: shape \(3,\)"),
    ([[0.1]], r"action: shape \(1, 1\)"),
    ("up", "action: 'up'"),
    ([], r"action: shape \(0,\)"),
]


@pytest.mark.parametrize("action,match", STEP)
def test_step_refuses_a_bad_action_and_leaves_the_state(action, match):
    env = auvtrack.TrackingEnv(p=0.5, seed=2)
    twin = auvtrack.TrackingEnv(p=0.5, seed=2)
    env.reset()
    twin.reset()
    with pytest.raises(ValueError, match=match):
        env.step(action)
    a = np.array([0.5, 0.5])
    obs, reward, *_ = env.step(a)
    want, want_reward, *_ = twin.step(a)
    assert np.array_equal(obs, want) and reward == want_reward and np.isfinite(reward)


def test_the_vector_env_checks_every_row_before_stepping_any():
    vec = auvtrack.VectorTrackingEnv(3, p=0.25)
    twin = auvtrack.VectorTrackingEnv(3, p=0.25)
    vec.reset(seed=4)
    twin.reset(seed=4)
    bad = np.zeros((3, 2))
    bad[2, 1] = NAN
    with pytest.raises(ValueError, match=r"actions\[2\]"):
        vec.step(bad)
    with pytest.raises(ValueError, match=r"actions: shape \(2, 2\)"):
        vec.step(np.zeros((2, 2)))
    good = np.full((3, 2), 0.1)
    assert np.array_equal(vec.step(good)[0], twin.step(good)[0])
    for kwargs, match in [({"options": {"kappa": 2.0}}, "kappa"), ({"seed": [1, 2]}, "seed: 2 seeds"),
                          ({"seed": [0, -1, 2]}, r"seed\[1\]")]:
        with pytest.raises(ValueError, match=match):
            vec.reset(**kwargs)
    for n in [0, -1, 2.5, "3"]:
        with pytest.raises(ValueError, match="num_envs"):
            auvtrack.VectorTrackingEnv(n)
