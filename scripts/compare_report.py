#!/usr/bin/python3
"""Summary of an APB comparison (scripts/compare): for every run directory, the evaluation
return at fixed step counts (mean +- std over seeds) and the area under the curve (trapezoid
over the evaluation points, divided by the step range: the mean return over training), and a
plot of the curves in the style of the paper's Figures 4 and 7.

usage: scripts/compare_report.py DIR=LABEL [DIR=LABEL ...] --out FILE.png
"""
import argparse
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
            return np.asarray(f["steps"][:]), np.asarray(f["returns"][:])
    except (OSError, KeyError) as e:
        sys.exit(f"compare_report: cannot read {path}: {e}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    curves = []
    for spec in args.runs:
        run_dir, _, label = spec.partition("=")
        steps, returns = load(run_dir)
        curves.append((label or run_dir, steps, returns))
    # fixed step counts: the evaluation steps nearest a quarter, half and all of the shortest
    # budget (labelled with the step actually read, not the fraction)
    shortest = min((s for _, s, _ in curves), key=lambda s: s[-1])
    last = int(shortest[-1])
    checkpoints = sorted({int(shortest[np.argmin(np.abs(shortest - c))])
                          for c in (last // 4, last // 2, last)})
    header = f"{'method':<34}" + "".join(f"{'@' + str(c):>18}" for c in checkpoints) + f"{'AUC':>18}"
    print(header)
    for label, steps, returns in curves:
        row = f"{label:<34}"
        for c in checkpoints:
            i = int(np.argmin(np.abs(steps - c)))
            row += f"{returns[i].mean():>10.1f} ± {returns[i].std():<5.1f}"
        span = float(steps[-1] - steps[0]) or 1.0
        auc = np.trapz(returns, steps, axis=0) / span  # per seed
        row += f"{auc.mean():>10.1f} ± {auc.std():<5.1f}"
        print(row)
    print(f"(mean ± std over {curves[0][2].shape[1]} seeds; AUC = mean return over training)")
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, steps, returns in curves:
        m, s = returns.mean(axis=1), returns.std(axis=1)
        ax.plot(steps, m, label=label)
        ax.fill_between(steps, m - s, m + s, alpha=0.2)
    ax.set_xlabel("environment steps on the OOD task")
    ax.set_ylabel("evaluation return")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
