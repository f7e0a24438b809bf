"""CI check of `make smoke`: the three Table 2 outputs exist, have the 9 cells, hold finite numbers, and the
verdicts table decides each of the paper's claims."""
import csv
import math
import pathlib
import sys

root = pathlib.Path(sys.argv[1])
for name in ["table2.md", "table2.csv", "table2.tex", "figures/learning_curves.png", "figures/learning_curves.svg"]:
    assert (root / name).is_file() and (root / name).stat().st_size > 0, f"missing {root / name}"
rows = list(csv.DictReader(open(root / "table2.csv")))
assert len(rows) == 9, f"expected 9 cells, found {len(rows)}"
cells = {(r["algorithm"], float(r["p"])) for r in rows}
assert cells == {(a, p) for a in ["ddpg", "per-ddpg", "aerdpg"] for p in [0.0, 0.25, 0.5]}, cells
for r in rows:
    for col in ["average_reward_mean", "average_reward_ci_low", "average_reward_ci_high", "average_reward_iqm",
                "reward_variance_mean", "paper_average_reward", "paper_reward_variance", "paper_episodes"]:
        v = float(r[col])
        assert math.isfinite(v), f"{col} of {r['algorithm']} p={r['p']} is {v}"
    assert int(r["seeds_done"]) == 1 and int(r["seeds_failed"]) == 0
md = (root / "table2.md").read_text()
assert md.count("\n| ") >= 10, "the markdown table should have a header and 9 rows"
assert (root / "table2.tex").read_text().count("\\\\") >= 10
verdicts = list(csv.DictReader(open(root / "verdicts.csv")))
assert len(verdicts) == 18, f"expected 3 claims x 2 algorithms x 3 p verdicts, found {len(verdicts)}"
for v in verdicts:
    assert 0.0 <= float(v["p_better"]) <= 1.0, v
    # One seed a cell at smoke size: too few runs to decide.
    assert v["verdict"] == "too few runs", v
print(f"table2 outputs OK: {len(rows)} cells, {len(verdicts)} verdicts")
