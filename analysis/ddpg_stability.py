"""Summarise a learner-stability probe (experiments/ddpg-stability.toml,
experiments/curriculum-samplers.toml) as Markdown tables.

    .venv/bin/python analysis/ddpg_stability.py results/ddpg-stability [path/to/auvtrack]

Per run: the metrics `auvtrack report` defines and writes to runs.parquet (episodes to -40 from
the trailing 10-episode mean of R_f, the late-stage median R_f), and what `auvtrack policy`
finds in the final actor and critic (share of saturated action components, share of offset axes
pushed towards the target, share of rest states where Q > 0, and the span of Q over them; the
critic is a heavy file: `auvtrack verify --keep` brings it back to a committed run). Per
algorithm and variant: the same over seeds. Runs `auvtrack report` first.
"""
from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import polars as pl

import auvtrack_results as ar


def field_summary(binary: str, run_dir: pathlib.Path) -> dict:
    out = subprocess.run([binary, "policy", str(run_dir), "--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)["summary"]


def per_run(results: pathlib.Path, binary: str) -> pl.DataFrame:
    subprocess.run([binary, "report", str(results)], check=True, capture_output=True)
    table = ar.runs(results)
    metrics = ar.per_run_metrics(results, table).join(table.select("run", "algorithm"), on="run")
    rows = []
    for m in metrics.iter_rows(named=True):
        field = field_summary(binary, results / m["run"])
        rows.append({
            "algorithm": m["algorithm"],
            "variant": m["variant"],
            "seed": int(m["seed"]),
            "to_40": m["episodes_to_40"],
            "late_median": m["late_median"],
            "saturated": field["saturated"],
            "towards": field["towards_target"],
            "q_positive": field["positive_q"],
            "q_max": field["q_range"][1],
            # A critic whose Q is the same at every state gives the actor no gradient.
            "q_span": field["q_range"][1] - field["q_range"][0],
        })
    return pl.DataFrame(rows).sort(["algorithm", "variant", "seed"])


def per_variant(runs: pl.DataFrame) -> pl.DataFrame:
    return (
        runs.group_by(["algorithm", "variant"], maintain_order=True)
        .agg(
            pl.len().alias("seeds"),
            pl.col("to_40").is_not_null().sum().alias("reached"),
            pl.col("to_40").drop_nulls().sort().alias("episodes_to_40"),
            pl.col("late_median").median(),
            pl.col("towards").mean(),
            (pl.col("q_positive") > 0.5).sum().alias("runs_mostly_q_positive"),
            (pl.col("q_span") < 1e-3).sum().alias("runs_constant_q"),
        )
        .sort(["algorithm", "variant"])
    )


def markdown(df: pl.DataFrame) -> str:
    def cell(v):
        if isinstance(v, float):
            return f"{v:.2f}" if abs(v) < 10 else f"{v:.0f}"
        if isinstance(v, (list, pl.Series)):
            return ", ".join(str(x) for x in v) or "-"
        return str(v)

    return ar.markdown(df, cell)


def main() -> None:
    results = pathlib.Path(sys.argv[1])
    binary = sys.argv[2] if len(sys.argv) > 2 else "target/release/auvtrack"
    runs = per_run(results, binary)
    print("## Per variant\n")
    print(markdown(per_variant(runs)))
    print("\n## Per run\n")
    print(markdown(runs))


if __name__ == "__main__":
    main()
