"""What each sampler saw and did, phase by phase of training, from what every run logged per
episode (episodes.parquet): the mean |TD error| of the sampled batches (in the learner's units,
rewards x agent.reward_scale; with twin critics the larger of the two, the sample's priority),
that mean over LAP's minimum priority m where m is at work (LAP's sampling, or a Huber or PAL
loss: above 1 the priorities and the loss's bend are both at work, below it LAP is close to
uniform replay of half the squared error), the critic's
loss, the spread max P / min P and normalised entropy of the sampling law, and R_f.

    .venv/bin/python analysis/replay_phases.py results/sound-learners

Phases: the first 50 episodes of learning (from the first episode with an update), the next
150, the rest of the first half, and the second half (the report's late stage at its default,
episodes 1000..1999 of 2000). Per algorithm (per variant, algorithm and loss where the runs
have variants, as results/lap-decomposed's): the median over its runs of each run's phase mean.
"""
from __future__ import annotations

import json
import pathlib
import sys

import polars as pl

import auvtrack_results as ar


def phase_bounds(episodes: int, learning_start: int) -> list[tuple[str, int, int]]:
    half = episodes // 2
    cuts = [learning_start, learning_start + 50, learning_start + 200, half, episodes]
    return [(f"{a}..{b - 1}", a, b) for a, b in zip(cuts, cuts[1:]) if a < b]


def run_config(results: pathlib.Path, run: str) -> dict:
    return json.loads((results / run / "config.json").read_text())["config"]


def lap_min_priority(config: dict) -> float:
    # Left out of the record at its default (core/src/config: keys added later).
    return float(config["replay"].get("lap_min_priority", 0.01))


def critic_loss(config: dict) -> str:
    # Left out at its default, the algorithm's own: Huber for LAP, else MSE.
    return config["agent"].get("critic_loss") or ("huber" if config["algorithm"] == "lap" else "mse")


def per_run(results: pathlib.Path) -> pl.DataFrame:
    table = ar.runs(results)
    episodes = ar.episodes(results, table).collect()
    rows = []
    for run in table.iter_rows(named=True):
        e = episodes.filter(pl.col("run") == run["run"])
        learning = e.filter(pl.col("updates") > 0)
        if learning.is_empty():
            continue
        config = run_config(results, run["run"])
        m = lap_min_priority(config)
        loss = critic_loss(config)
        # m is at work where LAP samples by it or the loss (Huber, PAL) bends at it.
        uses_m = run["algorithm"] == "lap" or loss != "mse"
        for name, lo, hi in phase_bounds(run["episodes"], int(learning["episode"].min())):
            s = e.filter((pl.col("episode") >= lo) & (pl.col("episode") < hi))
            td = s["mean_abs_td"].mean()
            rows.append({
                "variant": run["variant"],
                "algorithm": run["algorithm"],
                "loss": loss,
                "seed": run["seed"],
                "phase": name,
                "phase_start": lo,
                "mean_abs_td": td,
                "td_over_m": td / m if uses_m and td is not None else None,
                "critic_loss": s["critic_loss"].mean(),
                "priority_spread": s["priority_spread"].median(),
                "priority_entropy": s["priority_entropy"].mean(),
                "R_f": s["return_final"].mean(),
            })
    return pl.DataFrame(rows)


def per_algorithm(runs: pl.DataFrame) -> pl.DataFrame:
    """Per algorithm (per variant and algorithm where the runs have variants) and phase."""
    value_columns = ["mean_abs_td", "td_over_m", "critic_loss", "priority_spread", "priority_entropy", "R_f"]
    keys = ["algorithm"] if (runs["variant"] == "").all() else ["variant", "algorithm", "loss"]
    return (
        runs.group_by([*keys, "phase", "phase_start"])
        .agg(pl.len().alias("runs"), *[pl.col(c).median() for c in value_columns])
        .sort([*keys, "phase_start"])
        .drop("phase_start")
    )


def markdown(df: pl.DataFrame) -> str:
    def cell(v):
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        return str(v)

    return ar.markdown(df, cell)


def main() -> None:
    results = pathlib.Path(sys.argv[1])
    print(markdown(per_algorithm(per_run(results))))


if __name__ == "__main__":
    main()
