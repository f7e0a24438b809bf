"""The REMUS AUV target-tracking task of auvtrack (Shi et al. 2022) for Python learners.

    import gymnasium as gym
    import auvtrack
    env = gym.make("auvtrack/REMUSTracking-v0", p=0.25)
    env = auvtrack.TrackingEnv(p=0.25, seed=0, **{"env.sigma_obs": 0.0})

The environment is the Rust crate auvtrack-core itself, stepped through a binding: the same
dynamics, target motion, sensor noise, reward and random streams as `auvtrack train`.
"""
from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np

from . import _core

__all__ = ["TrackingEnv", "VectorTrackingEnv", "pd_action", "config_keys"]

config_keys = _core.config_keys


def pd_action(obs, dt: float = 0.1) -> np.ndarray:
    """The SPEC PD controller's action (Kp 2, Kd 1.25) for a 7-value observation, which
    carries the previous sensor reading the derivative needs; `dt` is the environment step."""
    return _core.pd_action(np.asarray(obs, dtype=np.float64), dt)


def _finite(value: Any) -> bool:
    """Whether a setting holds only finite numbers (lists included); JSON has no inf or nan."""
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    if isinstance(value, (float, np.floating)):
        return bool(np.isfinite(value))
    return True


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays as the Python values JSON takes."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _number(name: str, value: Any, allowed: str) -> float:
    """`value` as a float, or a ValueError naming the argument and what is allowed."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {value!r}; allowed: {allowed}") from None
    if not np.isfinite(x):
        raise ValueError(f"{name}: {value!r}; allowed: {allowed}")
    return x


def _seed(name: str, seed: Any) -> int | None:
    """A seed: None or an integer in [0, 2**64)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, float)) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
        raise ValueError(f"{name}: {seed!r}; allowed: None or an integer in [0, 2**64)")
    return int(seed)


def _overrides(p: float, overrides: dict[str, Any]) -> str:
    """Dotted config keys as `auvtrack train --set` takes them, as JSON for the core."""
    settings = {"env.p": _number("p", p, "a probability in [0, 1]")}
    for key, value in overrides.items():
        value = _plain(value)
        if not _finite(value):
            raise ValueError(f"{key}: {value!r}; allowed: finite numbers only (no inf or nan)")
        try:
            json.dumps(value)
        except TypeError:
            raise ValueError(f"{key}: {value!r}; allowed: a number, boolean, string or list") from None
        settings[key] = value
    return json.dumps(settings)


def _reset_options(options: dict[str, Any] | None, kappa: float) -> tuple[float, str]:
    """The (kappa, start) of `reset(options=...)`, or a ValueError naming the bad option."""
    options = dict(options or {})
    unknown = sorted(set(options) - {"kappa", "start"})
    if unknown:
        raise ValueError(f"reset options: unknown {unknown}; allowed: kappa, start")
    kappa = _number("kappa", options.get("kappa", kappa), "a reward weight in [0, 1]")
    if not 0.0 <= kappa <= 1.0:
        raise ValueError(f"kappa: {kappa}; allowed: a reward weight in [0, 1]")
    start = options.get("start", "train")
    if start not in ("train", "test"):
        raise ValueError(f"start: {start!r}; allowed: \"train\" (the training annulus) or \"test\" (the SPEC evaluation start)")
    return kappa, start


def _actions(actions: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """`actions` as float64 of `shape`, or a ValueError naming `name` and the shape allowed."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {actions!r}; allowed: numbers, shape {shape}") from None
    if a.size != int(np.prod(shape)):
        raise ValueError(f"{name}: shape {a.shape}; allowed: shape {shape}, finite values clipped to [-1, 1]")
    return np.ascontiguousarray(a.reshape(shape))


_OBS = gym.spaces.Box(-np.inf, np.inf, shape=(7,), dtype=np.float64)
_ACT = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)


class TrackingEnv(gym.Env):
    """A REMUS AUV tracking a randomly manoeuvring target in the vertical plane (SPEC §1).

    Observation: 7 values, [obs_{t-1}, obs_t, sin theta, cos theta, v] (noisy relative
    position, the target's heading and speed). Action: normalised forces in [-1, 1]^2.
    Reward: the SPEC reward at `kappa` (default 0.5, the stationary weight; the overrides
    `env.reward.position`, `.speed`, `.action` = "norm" | "squared" give the other readings of
    its terms). Episodes end by a time limit only: `terminated` is always False, `truncated`
    True at step 200.

    `p`: the target's manoeuvre probability. `seed`: the first reset's seed (None: fresh
    entropy). Keyword overrides are config keys as `--set` takes them
    (`**{"env.sigma_obs": 0}`); an unknown key or bad value raises ValueError naming it.
    `reset(options={"kappa": k, "start": "train" | "test"})`: the reward weight and the start
    (the training annulus, or the SPEC evaluation start).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, p: float = 0.0, seed: int | None = None, kappa: float = 0.5,
                 render_mode: str | None = None, **overrides: Any):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r}; allowed: None or \"rgb_array\"")
        self.kappa, _ = _reset_options(None, kappa)
        self._first_seed = _seed("seed", seed)
        self._core = _core.Env(_overrides(p, overrides))
        self.config = json.loads(self._core.config_json())
        self.observation_space = _OBS
        self.action_space = _ACT
        self.render_mode = render_mode
        self._started = False
        self._last_info: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = _seed("seed", seed)
        kappa, start = _reset_options(options, self.kappa)
        super().reset(seed=seed)
        if seed is None and not self._started:
            # The first episode: the constructor's seed, else fresh entropy.
            seed = self._first_seed
            if seed is None:
                seed = int(np.random.SeedSequence().entropy % 2**63)
        self._started = True
        obs = self._core.reset(seed, kappa, start)
        self._last_info = {}
        return obs, {}

    def step(self, action):
        obs, reward, truncated, info = self._core.step(_actions(action, (2,), "action"))
        self._last_info = info
        return obs, float(reward), False, bool(truncated), info

    def episode_return(self, position: float, speed: float, action: float, kappa: float | None = None) -> float:
        """The return of an episode whose reward terms (info's position_term, speed_term,
        action_term) summed to these, priced at `kappa` (default kappa_final: R_f)."""
        k = self.config["env"]["kappa_final"] if kappa is None else kappa
        return self._core.episode_return(position, speed, action, k)

    def kappa_at(self, episode: int) -> float:
        """The reward weight of training episode `episode` under the SPEC's kappa ramp."""
        return self._core.kappa_at(episode)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return _render(self._last_info)


def _render(info: dict[str, Any], size: int = 200, extent: float = 2.0) -> np.ndarray:
    """The AUV (blue) and the target (orange) in a frame centred on the AUV, Y right, Z down."""
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    eta = info.get("eta", [0.0, 0.0])

    def dot(y, z, colour, r):
        cy = int((y / extent + 1) * size / 2)
        cz = int((z / extent + 1) * size / 2)
        ys, zs = np.ogrid[:size, :size]
        img[((ys - cz) ** 2 + (zs - cy) ** 2) <= r * r] = colour

    dot(0.0, 0.0, (51, 128, 255), 6)
    dot(float(eta[0]), float(eta[1]), (255, 102, 26), 4)
    return img


class VectorTrackingEnv(gym.vector.VectorEnv):
    """`num_envs` TrackingEnvs stepped together in Rust, one call per step on NumPy arrays,
    with gymnasium's next-step autoreset (as SyncVectorEnv's default): the step after an
    episode's last returns the next episode's first observation, reward 0. `reset(seed=s)`
    seeds environment i with s + i, as SyncVectorEnv does."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, p: float = 0.0, kappa: float = 0.5, **overrides: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs: {num_envs!r}; allowed: an integer >= 1")
        self.kappa, _ = _reset_options(None, kappa)
        self._core = _core.VecEnv(int(num_envs), _overrides(p, overrides))
        self.num_envs = int(num_envs)
        self.single_observation_space = _OBS
        self.single_action_space = _ACT
        self.observation_space = gym.vector.utils.batch_space(_OBS, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(_ACT, self.num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        kappa, start = _reset_options(options, self.kappa)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [_seed("seed", int(seed) + i) for i in range(self.num_envs)]
        else:
            seeds = [_seed(f"seed[{i}]", s) for i, s in enumerate(seed)]
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds; allowed: one per environment ({self.num_envs}) or one int")
        return self._core.reset(seeds, kappa, start), {}

    def step(self, actions):
        obs, rewards, terminated, truncated = self._core.step(
            _actions(actions, (self.num_envs, 2), "actions")
        )
        return obs, rewards, terminated, truncated, {}


gym.register(id="auvtrack/REMUSTracking-v0", entry_point="auvtrack:TrackingEnv", max_episode_steps=None)
