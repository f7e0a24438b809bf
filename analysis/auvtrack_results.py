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
REPOSITORY = pathlib.Path(__file__).resolve().parent.parent


def shown(path: str | pathlib.Path) -> str:
    """`path` as a notebook prints it: relative to the repository where it lies inside it, so
    that an executed notebook's outputs do not depend on where the clone is."""
    p = pathlib.Path(path).resolve()
    try:
        return p.relative_to(REPOSITORY).as_posix()
    except ValueError:
        return str(p)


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


def score_panels(results: str | pathlib.Path, run_table: pl.DataFrame, setting: str, column: str | None = None):
    """One panel per p: every run's late-stage score (the report's `late_median`, the median R_f
    over the late stage) for each value of the run table's `setting`, and the cell's IQM with its
    stratified-bootstrap interval as the report's statistics.csv gives them (its column
    `column`, by default the same name)."""
    import matplotlib.pyplot as plt

    metrics = per_run_metrics(results, run_table)
    stats = report_table(results, "statistics")
    column = column or setting
    ps = sorted(metrics["p"].unique().to_list())
    values = sorted(metrics[setting].unique().to_list())
    fig, axes = plt.subplots(1, len(ps), figsize=(4.5 * len(ps) + 1, 4), sharey=True, squeeze=False)
    low = 0.0
    for ax, p in zip(axes[0], ps):
        for i, v in enumerate(values):
            scores = metrics.filter((pl.col("p") == p) & (pl.col(setting) == v))["late_median"].drop_nulls().to_numpy()
            ax.scatter(np.full(scores.size, i), scores, s=14, alpha=0.6)
            low = min([low, *scores])
            cell = stats.filter((pl.col("p").cast(pl.Float64) == p) & (pl.col(column).cast(metrics[setting].dtype) == v))
            if cell.height and cell["score_iqm_ci_low"][0] is not None:
                m, lo, hi = (float(cell[c][0]) for c in ("score_iqm", "score_iqm_ci_low", "score_iqm_ci_high"))
                ax.errorbar(i, m, yerr=[[m - lo], [hi - m]], fmt="s", color="k", capsize=4)
        ax.set_xticks(range(len(values)), [f"{v:g}" if isinstance(v, float) else v for v in values], rotation=35, ha="right", fontsize=8)
        ax.axhline(THRESHOLD, color="k", ls="--", lw=1)
        ax.set_title(f"p = {p:g}"); ax.grid(alpha=0.3)
    # Runaway runs score in the thousands below zero: symmetric-log beyond -100 keeps every run
    # in view without squashing the ones near the threshold.
    axes[0][0].set_yscale("symlog", linthresh=100)
    axes[0][0].set_ylim(min(-100.0, 1.2 * low), 0)
    axes[0][0].set_ylabel("late-stage score (median R_f; log beyond -100)")
    fig.tight_layout()
    return fig


def report_table(results: str | pathlib.Path, name: str, required: bool = True) -> pl.DataFrame | None:
    """A table `auvtrack report` wrote beside the runs (`statistics`, `over_reference`,
    `over_reference_across_p`, `improvement`, `table2`): the across-seed statistics have one
    definition, the report's. None for a table the report writes only for some sweeps (the
    comparisons need a finished run of the reference, the across-p one two p or more) when not
    `required`."""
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


def markdown(df: pl.DataFrame, cell) -> str:
    """`df` as a Markdown table: a missing value as "-", every other written by `cell` (the
    caller's rounding)."""
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join("-" if v is None else cell(v) for v in row) + " |" for row in df.iter_rows()]
    return "\n".join(lines)
