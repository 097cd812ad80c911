#!/usr/bin/python3
"""Says in words whether two adaptation runs (apb adapt output dirs, K seeds each) separate:
the difference of their mean final return and of their mean AUC with a seeded 95% bootstrap
interval (scripts/repro/stats.py); resolved when the interval excludes 0.

usage: scripts/demo_verdict.py DIR_A=LABEL_A DIR_B=LABEL_B
"""
import os
import sys

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from repro import stats  # noqa: E402


def load(spec):
    path, _, label = spec.partition("=")
    try:
        with h5py.File(os.path.join(path, "curve.h5"), "r") as f:
            steps, returns = np.asarray(f["steps"][:]), np.asarray(f["returns"][:])
    except (OSError, KeyError) as e:
        sys.exit(f"demo_verdict: cannot read {path}/curve.h5: {e}")
    return label or path, steps, returns


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    (la, sa, ra), (lb, sb, rb) = load(sys.argv[1]), load(sys.argv[2])
    if sa[-1] != sb[-1]:
        sys.exit(f"demo_verdict: the runs end at different steps ({sa[-1]}, {sb[-1]})")
    words = []
    for name, a, b in (("final return", ra[-1], rb[-1]),
                       ("AUC", stats.auc(sa, ra), stats.auc(sb, rb))):
        d, lo, hi = stats.bootstrap_diff(a, b)
        words.append(f"{name}: {la} − {lb} = {d:+.1f}, 95% bootstrap CI [{lo:+.1f}, {hi:+.1f}] "
                     f"over {len(a)} and {len(b)} seeds: " +
                     (f"they separate ({la if lo > 0 else lb} ahead)" if lo > 0 or hi < 0
                      else "they do NOT separate (the interval contains 0)"))
    print(f"at {sa[-1]} steps:\n  " + "\n  ".join(words))
    if min(ra.shape[1], rb.shape[1]) < 5:
        print(f"  (with {min(ra.shape[1], rb.shape[1])} seeds a bootstrap interval is narrower "
              "than the truth: a hint, not a test; results/ has the 10-seed comparisons)")


if __name__ == "__main__":
    main()
