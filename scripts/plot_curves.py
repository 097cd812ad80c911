#!/usr/bin/python3
"""Plots evaluation curves written by apb (DIR/curve.h5): mean over learners (seeds) with a
band of one standard deviation, one line per run directory, in the style of the paper's
learning-curve figures. Also prints the table of mean +- std at every evaluation step.

usage: scripts/plot_curves.py RUN_DIR[=LABEL] [RUN_DIR[=LABEL] ...] --out FILE.png [--title T]
                              [--reference CSV[=LABEL] ...] [--learners seeds|tasks]
--reference draws a published curve (CSV with columns step,mean,std; '#' lines are comments,
e.g. data/reference/) dashed, with its band, for comparison.
"""
import argparse
import csv
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def load(run_dir):
    path = f"{run_dir}/curve.h5"
    try:
        with h5py.File(path, "r") as f:
            steps = np.asarray(f["steps"][:])
            returns = np.asarray(f["returns"][:])
    except (OSError, KeyError) as e:
        sys.exit(f"plot_curves: cannot read {path}: {e}")
    if returns.ndim != 2 or returns.shape[0] != steps.shape[0]:
        sys.exit(f"plot_curves: {path}: 'returns' has shape {returns.shape}, steps {steps.shape}")
    return steps, returns


def load_reference(path):
    try:
        with open(path) as f:
            rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
        columns = rows[0].keys() if rows else ()
        missing = [c for c in ("step", "mean", "std") if c not in columns]
        if missing:
            sys.exit(f"plot_curves: reference {path} lacks the column(s) {missing}")
        return tuple(np.array([float(r[c]) for r in rows]) for c in ("step", "mean", "std"))
    except (OSError, ValueError) as e:
        sys.exit(f"plot_curves: cannot read reference {path}: {e}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", help="run directories, optionally DIR=label")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    ap.add_argument("--learners", default="seeds", choices=["seeds", "tasks"],
                    help="what the learners of a run are: seeds of one task, or tasks")
    ap.add_argument("--reference", action="append", default=[],
                    help="published curve CSV (step,mean,std), optionally CSV=label")
    args = ap.parse_args()
    fig, ax = plt.subplots(figsize=(6, 4))
    for spec in args.reference:
        path, _, label = spec.partition("=")
        steps, mean, std = load_reference(path)
        line, = ax.plot(steps, mean, linestyle="--", label=label or path)
        ax.fill_between(steps, mean - std, mean + std, alpha=0.12, color=line.get_color())
    for spec in args.runs:
        run_dir, _, label = spec.partition("=")
        steps, returns = load(run_dir)
        mean, std = returns.mean(axis=1), returns.std(axis=1)
        label = label or run_dir
        line, = ax.plot(steps, mean, label=f"{label} ({returns.shape[1]} {args.learners})")
        ax.fill_between(steps, mean - std, mean + std, alpha=0.25, color=line.get_color())
        print(f"# {label}: mean +- std over {returns.shape[1]} {args.learners}")
        for s, m, d in zip(steps, mean, std):
            print(f"{s:>9d} {m:10.1f} {d:8.1f}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return")
    ax.set_title(args.title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
