"""Reading auvtrack results with polars: finished runs, their configs and their episodes.

Only what the harness wrote is read: each run directory's config.json (the resolved config),
episodes.parquet (one row per training episode), the DONE marker, and the per-run metrics
`auvtrack report` writes (runs.parquet), so that every metric has one definition: the report's.
"""
from __future__ import annotations

import json
import pathlib

import numpy as np
import polars as pl

THRESHOLD = -40.0
WINDOW = 10


def schedule_label(alpha: dict) -> str:
    """A name for an alpha schedule, from the recorded config (not from the variant's name)."""
    shape, a, b = alpha["shape"], alpha["start"], alpha["end"]
    if shape == "constant":
        return f"constant {b:g}"
    if shape == "linear":
        return f"linear {a:g}->{b:g}, episodes {alpha['begin_episode']}-{alpha['end_episode']}"
    if shape == "step":
        return f"step {a:g}->{b:g} at episode {alpha['end_episode']}"
    return f"exponential {a:g}->{b:g} from episode {alpha['begin_episode']}, tau {alpha['time_constant']:g}"


def runs(results: str | pathlib.Path) -> pl.DataFrame:
    """One row per finished run: id, variant, algorithm, p, seed, and the ablated settings."""
    rows = []
    for d in sorted(pathlib.Path(results).iterdir()):
        if not (d / "DONE").exists():
            continue
        meta = json.loads((d / "config.json").read_text())
        cfg = meta["config"]
        alpha = cfg["replay"]["alpha"]
        rows.append({
            "run": d.name,
            "variant": meta.get("variant") or "",
            "algorithm": cfg["algorithm"],
            "p": float(cfg["env"]["p"]),
            "seed": int(cfg["seed"]),
            "episodes": int(cfg["train"]["episodes"]),
            "capacity": int(cfg["replay"]["capacity"]),
            "offset_b": float(cfg["replay"]["offset_b"]),
            "alpha_shape": alpha["shape"],
            "alpha_end_episode": int(alpha["end_episode"]),
            "schedule": schedule_label(alpha),
        })
    if not rows:
        raise FileNotFoundError(f"no finished runs (with DONE) under {results}")
    return pl.DataFrame(rows)


def episodes(results: str | pathlib.Path, run_table: pl.DataFrame) -> pl.LazyFrame:
    """Lazy scan of every finished run's episodes, joined to its config columns."""
    paths = [str(pathlib.Path(results) / r / "episodes.parquet") for r in run_table["run"]]
    lf = pl.scan_parquet(paths, include_file_paths="path")
    lf = lf.with_columns(pl.col("path").str.split("/").list.get(-2).alias("run")).drop("path")
    return lf.join(run_table.lazy(), on="run", how="inner").sort(["run", "episode"])


def per_run_metrics(results: str | pathlib.Path, run_table: pl.DataFrame) -> pl.DataFrame:
    """The per-run metrics `auvtrack report RESULTS` wrote to RESULTS/runs.parquet (late-stage
    average reward, variance and median R_f; episodes to -40 from the trailing mean and from a
    single raw episode), joined to the run table's labels. Run the report first."""
    path = pathlib.Path(results) / "runs.parquet"
    if not path.exists():
        raise FileNotFoundError(f"{path}: run `auvtrack report {results}` first (it defines the metrics)")
    metrics = pl.read_parquet(path).filter(pl.col("state") == "done").rename(
        {"episodes_to_threshold": "episodes_to_40", "episodes_to_threshold_raw": "episodes_to_40_raw"}
    )
    keys = run_table.select("run", "variant", "schedule", "p", "seed", "offset_b")
    cols = ["run", "average_reward", "reward_variance", "late_median", "episodes_to_40", "episodes_to_40_raw"]
    return keys.join(metrics.select(cols), on="run", how="left").sort("run")


def bootstrap_ci(values, reps: int = 10_000, confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean (resampling seeds, as rliable does per task)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(reps, v.size))].mean(axis=1)
    tail = (1 - confidence) / 2
    return (float(np.quantile(means, tail)), float(np.quantile(means, 1 - tail)))


def summarise(metrics: pl.DataFrame, by: str) -> pl.DataFrame:
    """Per value of `by`: mean and 95 % interval of the late average reward, and episodes to -40
    over the seeds that reached it."""
    rows = []
    for key in sorted(metrics[by].unique().to_list()):
        m = metrics.filter(pl.col(by) == key)
        avg = m["average_reward"].to_list()
        eps = [e for e in m["episodes_to_40"].to_list() if e is not None]
        lo, hi = bootstrap_ci(avg)
        elo, ehi = bootstrap_ci(eps)
        rows.append({
            by: key,
            "seeds": m.height,
            "average_reward": float(np.mean(avg)),
            "average_reward_ci": f"[{lo:.2f}, {hi:.2f}]",
            "reward_variance": float(np.mean(m["reward_variance"].to_list())),
            "reached_-40": f"{len(eps)}/{m.height}",
            "episodes_to_40": float(np.mean(eps)) if eps else float("nan"),
            "episodes_to_40_ci": f"[{elo:.0f}, {ehi:.0f}]" if eps else "n/a",
        })
    return pl.DataFrame(rows)


def curves(lf: pl.LazyFrame, by: str, column: str = "return") -> dict:
    """Per value of `by`: episode index, mean across seeds of the trailing 10-episode mean of
    `column`, and its 95 % bootstrap band."""
    smooth = lf.with_columns(pl.col(column).rolling_mean(WINDOW, min_samples=1).over("run").alias("smooth")).collect()
    out = {}
    for key in sorted(smooth[by].unique().to_list()):
        wide = (
            smooth.filter(pl.col(by) == key)
            .pivot(on="run", index="episode", values="smooth")
            .sort("episode")
        )
        x = wide["episode"].to_numpy() + 1
        y = wide.drop("episode").to_numpy()
        rng = np.random.default_rng(0)
        idx = rng.integers(0, y.shape[1], size=(500, y.shape[1]))
        boot = np.stack([y[:, i].mean(axis=1) for i in idx])
        out[key] = (x, y.mean(axis=1), np.quantile(boot, 0.025, axis=0), np.quantile(boot, 0.975, axis=0))
    return out


def report_table(results: str | pathlib.Path, name: str, required: bool = True) -> pl.DataFrame | None:
    """A table `auvtrack report` wrote beside the runs (`statistics`, `over_reference`,
    `over_reference_across_p`, `improvement`, `table2`): the across-seed statistics have one
    definition, the report's. None for a table the report writes only for some sweeps (the
    across-p one needs two p or more) when not `required`."""
    path = pathlib.Path(results) / f"{name}.csv"
    if not path.exists():
        if not required and (pathlib.Path(results) / "statistics.csv").exists():
            return None
        raise FileNotFoundError(f"{path}: run `auvtrack report {results}` first (make notebooks does)")
    return pl.read_csv(path)


def sampler_statistics(lf: pl.LazyFrame, by: str) -> pl.DataFrame:
    """Per value of `by` and episode, the mean over seeds of what the sampler recorded: the
    uniform share 1 - mu, the normalised entropy of P and its spread max P / min P."""
    return (
        lf.group_by(by, "episode")
        .agg(
            (1 - pl.col("priority_share")).mean().alias("uniform_share"),
            pl.col("priority_entropy").mean(),
            pl.col("priority_spread").mean(),
        )
        .sort(by, "episode")
        .collect()
    )
