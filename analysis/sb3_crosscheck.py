"""Cross-check with a peer's learner: Stable-Baselines3's DDPG and TD3 on the very environment
auvtrack trains on (auvtrack/REMUSTracking-v0, the Rust crate behind the binding), with the SPEC
learner settings, beside auvtrack's own DDPG on the same protocol.

    make crosscheck   # or: pip install ./python -r python/requirements-test.txt -r python/requirements-crosscheck.txt
    .venv/bin/python analysis/sb3_crosscheck.py results/sb3-crosscheck --algos td3 &   # one core each
    .venv/bin/python analysis/sb3_crosscheck.py results/sb3-crosscheck --algos ddpg &
    target/release/auvtrack report results/sb3-crosscheck --set report.late_from=0.667
    .venv/bin/python analysis/sb3_crosscheck.py results/sb3-crosscheck --summary results/precision

Protocol: the precision study's (experiments/precision.toml: 1500 episodes, whose f32 DDPG runs
are auvtrack's side of the comparison), SPEC §2 otherwise: p = 0; actor 7-256-256-2 tanh; learning rates 5e-4;
batch 64; buffer 100 000; gamma 0.99; tau 0.01; Gaussian exploration N(0, 0.1^2); learning
starts when the buffer is full (100 000 steps); one update per step; rewards scaled by 0.01
for the learner; the kappa ramp of the reward over the first 200 episodes. One difference SB3
imposes: its critic reads concat(s, a) -> 256 -> 256 -> 1 (the paper's has two branches that
meet in the last hidden layer; auvtrack has both, `agent.critic_*_hidden`).

Each run becomes a run record of auvtrack's format (config.json, episodes.parquet with the
return and R_f of every training episode, DONE), under the variant `sb3-td3` or `sb3-ddpg`, so
that `auvtrack report` computes episodes to -40, the late-stage score and the late collapses
with the same definitions as for auvtrack's runs. The deterministic policy's steady-state offset
from the SPEC evaluation start (mean |y|, |z| over the last 50 of 200 samples, 100 episodes,
sensor noise on) goes to eval.json beside them.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import pathlib

import gymnasium as gym
import numpy as np
import polars as pl
import torch
from stable_baselines3 import DDPG, TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise

import auvtrack

REWARD_SCALE = 0.01


class Curriculum(gym.Wrapper):
    """The SPEC's kappa ramp across episodes, the learner's reward scale, and each episode's
    return and R_f (from the reward terms, priced by the crate's own formula)."""

    def __init__(self, env: auvtrack.TrackingEnv):
        super().__init__(env)
        self.core = env
        self.episode = -1
        self.rows: list[dict] = []
        self._sums = np.zeros(3)
        self._ret = 0.0

    def reset(self, **kwargs):
        self.episode += 1
        self._sums[:] = 0
        self._ret = 0.0
        options = dict(kwargs.pop("options", None) or {})
        options["kappa"] = self.core.kappa_at(self.episode)
        return self.env.reset(options=options, **kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._ret += reward
        self._sums += [info["position_term"], info["speed_term"], info["action_term"]]
        if terminated or truncated:
            self.rows.append({
                "episode": self.episode,
                "return": self._ret,
                "return_final": self.core.episode_return(*self._sums),
                "kappa": self.core.kappa_at(self.episode),
            })
        return obs, REWARD_SCALE * reward, terminated, truncated, info


class Progress(BaseCallback):
    def __init__(self, wrapper: Curriculum, every: int = 100):
        super().__init__()
        self.wrapper, self.every, self.last = wrapper, every, 0

    def _on_step(self) -> bool:
        n = len(self.wrapper.rows)
        if n >= self.last + self.every:
            self.last = n
            rf = [r["return_final"] for r in self.wrapper.rows[-10:]]
            print(f"  episode {n}: trailing-10 R_f {np.mean(rf):.1f}", flush=True)
        return True


def steady_state_offset(model, seed: int, episodes: int = 100) -> dict:
    """Mean |y| and |z| over the last 50 samples of each evaluation episode (SPEC §3)."""
    env = auvtrack.TrackingEnv(p=0.0)
    ys, zs = [], []
    for e in range(episodes):
        obs, _ = env.reset(seed=10_000 * seed + e, options={"start": "test"})
        etas = []
        for _ in range(200):
            action, _ = model.predict(obs, deterministic=True)
            obs, _, _, truncated, info = env.step(action)
            etas.append(info["eta"])
        tail = np.abs(np.asarray(etas[-50:]))
        ys.append(tail[:, 0].mean())
        zs.append(tail[:, 1].mean())
    return {"steady_state_error_y": float(np.mean(ys)), "steady_state_error_z": float(np.mean(zs)), "episodes": episodes}


def write_record(out: pathlib.Path, algo: str, seed: int, episodes: int, rows: list[dict], evaluation: dict):
    """The run as an auvtrack record: config.json (auvtrack's resolved config of the task and
    protocol, variant sb3-<algo>), episodes.parquet, eval.json, DONE."""
    env = auvtrack.TrackingEnv(p=0.0)
    config = {
        "algorithm": "ddpg",
        "seed": seed,
        "env": env.config["env"],
        "agent": env.config["agent"],
        "replay": env.config["replay"],
        "train": {**env.config["train"], "episodes": episodes},
        "eval": env.config["eval"],
    }
    run_id = f"sb3-{algo}-{seed}"
    d = out / run_id
    d.mkdir(parents=True, exist_ok=True)
    meta = {"id": run_id, "experiment": out.name, "variant": f"sb3-{algo}", "cell": {"algorithm": "ddpg", "env.p": 0.0}, "config": config}
    (d / "config.json").write_text(json.dumps(meta, indent=2))
    pl.DataFrame(rows).with_columns(pl.col("episode").cast(pl.UInt64)).write_parquet(d / "episodes.parquet")
    (d / "eval.json").write_text(json.dumps(evaluation, indent=2))
    sha = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()
    done = {"code": {"peer": f"stable-baselines3 {algo}"}, "record": {f: sha(d / f) for f in ["config.json", "episodes.parquet"]}, "heavy": {}}
    (d / "DONE").write_text(json.dumps(done, indent=2))


def summary(out: pathlib.Path, ours: pathlib.Path) -> str:
    """The cross-check table: per learner, the report's per-run metrics (runs.csv of both
    reports: the same definitions for the peer's runs and auvtrack's) and the deterministic
    evaluation's steady-state error at p = 0 (SPEC §3: mean |y|, |z| over the last 50 samples)."""
    def offsets(run: pathlib.Path) -> tuple[float, float]:
        if (run / "eval.json").exists():
            e = json.loads((run / "eval.json").read_text())
            return e["steady_state_error_y"], e["steady_state_error_z"]
        e = pl.read_parquet(run / "eval.parquet").filter(pl.col("p") == 0.0)
        return e["steady_state_error_y"].mean(), e["steady_state_error_z"].mean()

    def spread(values, digits: int) -> str:
        """median [min, max] over the runs."""
        v = np.asarray(values, dtype=float)
        return f"{np.median(v):.{digits}f} [{v.min():.{digits}f}, {v.max():.{digits}f}]"

    peer = pl.read_csv(out / "runs.csv").with_columns(pl.col("variant").alias("learner"))
    own = (
        pl.read_csv(ours / "runs.csv")
        .filter((pl.col("algorithm") == "ddpg") & (pl.col("agent.precision") == "f32"))
        .with_columns(pl.lit("auvtrack ddpg").alias("learner"))
    )
    lines = [
        "| learner | runs | reached -40 | episodes to -40 (median of those reaching it) "
        "| late median R_f, median [min, max] | late collapses | steady-state mean abs y (m), median [min, max] "
        "| steady-state mean abs z (m), median [min, max] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for frame, root in [(peer, out), (own, ours)]:
        for learner in frame["learner"].unique(maintain_order=True):
            g = frame.filter(pl.col("learner") == learner).sort("seed")
            reached = g["episodes_to_threshold"].drop_nulls()
            late = g["late_median"]
            ys, zs = zip(*(offsets(root / r) for r in g["run"]))
            lines.append(
                f"| {learner} | {g.height} (seeds {', '.join(map(str, g['seed']))}) "
                f"| {reached.len()}/{g.height} "
                f"| {reached.median() if reached.len() else 'never'} "
                f"| {spread(late, 1)} "
                f"| {int(g['late_collapse'].sum())}/{g.height} "
                f"| {spread(ys, 3)} | {spread(zs, 3)} |"
            )
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=1500)
    ap.add_argument("--threads", type=int, default=1, help="PyTorch threads of this process")
    ap.add_argument("--algos", nargs="+", default=["td3", "ddpg"], choices=["td3", "ddpg"])
    ap.add_argument("--summary", type=pathlib.Path, metavar="OURS",
                    help="print the cross-check table against auvtrack's reported runs in OURS")
    args = ap.parse_args()
    if args.summary:
        print(summary(args.out, args.summary))
        return
    torch.set_num_threads(args.threads)
    for algo in args.algos:
        for seed in range(args.seeds):
            if (args.out / f"sb3-{algo}-{seed}" / "DONE").exists():
                continue
            print(f"{algo} seed {seed}: {args.episodes} episodes", flush=True)
            env = Curriculum(auvtrack.TrackingEnv(p=0.0, seed=seed))
            cls = TD3 if algo == "td3" else DDPG
            model = cls(
                "MlpPolicy", env, learning_rate=5e-4, buffer_size=100_000, learning_starts=100_000,
                batch_size=64, tau=0.01, gamma=0.99, train_freq=1, gradient_steps=1,
                action_noise=NormalActionNoise(np.zeros(2), 0.1 * np.ones(2)),
                policy_kwargs=dict(net_arch=dict(pi=[256, 256], qf=[256, 256])), seed=seed, device="cpu",
            )
            model.learn(total_timesteps=200 * args.episodes, callback=Progress(env))
            write_record(args.out, algo, seed, args.episodes, env.rows, steady_state_offset(model, seed))


if __name__ == "__main__":
    main()
