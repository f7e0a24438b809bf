"""Executes an analysis notebook headless against a results directory (nbclient).

    python analysis/run_notebooks.py NOTEBOOK RESULTS_DIR [--output OUT.ipynb]

The results directory reaches the notebook as AUVTRACK_RESULTS; any cell error fails.
"""
import argparse
import os
import pathlib
import sys

import nbformat
from nbclient import NotebookClient

parser = argparse.ArgumentParser()
parser.add_argument("notebook")
parser.add_argument("results")
parser.add_argument("--output", help="where to write the executed notebook (default: in place)")
args = parser.parse_args()

path = pathlib.Path(args.notebook)
nb = nbformat.read(path, as_version=4)
os.environ["AUVTRACK_RESULTS"] = str(pathlib.Path(args.results).resolve())

client = NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}})
client.execute()
out = pathlib.Path(args.output) if args.output else path
nbformat.write(nb, out)
print(f"executed {path} against {args.results} -> {out}", file=sys.stderr)
