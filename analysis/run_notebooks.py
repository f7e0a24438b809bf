"""Executes an analysis notebook headless against a results directory (nbclient).

    python analysis/run_notebooks.py NOTEBOOK RESULTS_DIR [--output OUT.ipynb]

The results directory reaches the notebook as AUVTRACK_RESULTS; any cell error fails. The
executed notebook keeps only what the records determine: the execution timestamps nbclient
adds to each cell are dropped, so executing it again on the same records gives the same
bytes (the notebooks print paths relative to the repository). The output's directory is
created if missing.
"""
import argparse
import os
import pathlib
import sys

import nbformat
from nbclient import NotebookClient

# Cell metadata that records when and how long a cell ran, not what it computed.
VOLATILE_CELL_METADATA = ("execution", "ExecuteTime")


def strip_volatile(nb) -> None:
    """Drops the execution timestamps of every cell, in place."""
    for cell in nb.cells:
        for key in VOLATILE_CELL_METADATA:
            cell.metadata.pop(key, None)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("notebook")
    parser.add_argument("results")
    parser.add_argument("--output", help="where to write the executed notebook (default: in place)")
    args = parser.parse_args()

    path = pathlib.Path(args.notebook)
    results = pathlib.Path(args.results)
    if not results.is_dir():
        sys.exit(f"{results}: no results directory here (RESULTS_DIR is an experiment directory with run records)")
    nb = nbformat.read(path, as_version=4)
    os.environ["AUVTRACK_RESULTS"] = str(results.resolve())

    client = NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    strip_volatile(nb)
    out = pathlib.Path(args.output) if args.output else path
    out.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, out)
    print(f"executed {path} against {args.results} -> {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
