"""Statistics of the figures: final return and AUC per seed, mean ± std over seeds, Student-t
95% intervals of a mean, and a seeded percentile bootstrap of a difference of means (same
inputs, same interval, on any machine)."""
import numpy as np

BOOTSTRAP_SEED = 20240915
BOOTSTRAP_RESAMPLES = 10000

# two-sided 95% Student t quantiles by degrees of freedom (1.96 beyond the table)
_T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
        9: 2.262, 10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131,
        16: 2.120, 17: 2.110, 18: 2.101, 19: 2.093, 20: 2.086, 25: 2.060, 30: 2.042}


def t95(dof):
    keys = [k for k in sorted(_T95) if k <= dof]
    return _T95[keys[-1]] if keys and dof <= 30 else 1.96


def auc(steps, returns):
    """Mean return over training per seed: trapezoid over the evaluation points divided by
    the step range (the AUC of scripts/compare_report.py). returns: (evals x seeds)."""
    steps = np.asarray(steps, dtype=float)
    span = float(steps[-1] - steps[0]) or 1.0
    r = np.asarray(returns, dtype=float)
    return ((r[1:] + r[:-1]) * 0.5 * np.diff(steps)[:, None]).sum(axis=0) / span


def mean_ci95(values):
    """(mean, half-width of the Student-t 95% interval of the mean)."""
    v = np.asarray(values, dtype=float)
    if len(v) < 2:
        return float(v.mean()), float("nan")
    return float(v.mean()), float(t95(len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))


def bootstrap_diff(a, b, resamples=BOOTSTRAP_RESAMPLES, seed=BOOTSTRAP_SEED):
    """mean(a) - mean(b) and its 95% percentile-bootstrap interval, resampling the seeds of
    each side independently (the two methods' seeds are independent runs)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2:
        raise ValueError("the bootstrap needs at least two seeds on each side")
    rng = np.random.default_rng(seed)
    ia = rng.integers(0, len(a), size=(resamples, len(a)))
    ib = rng.integers(0, len(b), size=(resamples, len(b)))
    diffs = a[ia].mean(axis=1) - b[ib].mean(axis=1)
    lo, hi = np.percentile(diffs, [2.5, 97.5])
    return float(a.mean() - b.mean()), float(lo), float(hi)


def verdict(lo, hi, first="APB", second="TD3"):
    """Words for a difference interval: resolved when it excludes 0."""
    if lo > 0:
        return f"resolved: {first} ahead"
    if hi < 0:
        return f"resolved: {second} ahead"
    return "unresolved (the interval contains 0)"
