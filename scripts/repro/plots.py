"""The figures of docs/results.md's reproduction section, in the style of the paper's figures:
learning curves (mean ± one std over seeds) one panel per experiment, and BC bars with 95%
intervals."""
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import FixedLocator  # noqa: E402
import numpy as np  # noqa: E402

COLORS = {"apb": "tab:blue", "scratch": "tab:orange", "random": "tab:green"}
# Figure 5's baselines, by label, away from APB's blue
BASELINE_COLORS = {"MAML-TRPO": "tab:red", "ANIL": "tab:purple", "CAVIA": "tab:brown",
                   "PEARL": "tab:olive", "VariBAD": "tab:cyan", "Meta-DT": "tab:pink"}
STYLES = {"param": "-", "action": "--"}


def _panels(n, width=4.2, height=3.2):
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, list(axes.flat[:n])


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def _seeds(n):
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _band(ax, steps, returns, color, label, fmt="-", alpha=0.15, **line):
    """The mean over seeds (returns: points x seeds) as a line, ± one std as a band."""
    m, s = returns.mean(axis=1), returns.std(axis=1)
    ax.plot(steps, m, fmt, color=color, label=label, **line)
    ax.fill_between(steps, m - s, m + s, alpha=alpha, color=color)


def _decorate(ax, title, xlabel, ylabel):
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def curves(panels, path, xlabel="environment steps on the OOD task"):
    """panels: [(title, [(label, method, protocol, Curves)])]"""
    fig, axes = _panels(len(panels))
    for ax, (title, lines) in zip(axes, panels):
        for label, method, protocol, c in lines:
            _band(ax, c.steps, c.returns, COLORS.get(method), f"{label} ({_seeds(c.seeds)})",
                  STYLES.get(protocol, "-"))
        _decorate(ax, title, xlabel, "evaluation return")
    _save(fig, path)


def baselines(panels, path):
    """Figure 5. panels: [(title, apb, [(label, BaselineSeeds)])]: APB's adaptation curve
    (label, Curves, or None) and each baseline's OOD test curve on one axis of OOD environment
    steps, symmetric-log so that a few test episodes (10^2-10^3 steps) and 50 gradient steps
    (10^5) both show; mean ± one std over seeds."""
    fig, axes = _panels(len(panels), width=4.6)
    for ax, (title, apb, lines) in zip(axes, panels):
        if apb is not None:
            label, c = apb
            _band(ax, c.steps, c.returns, COLORS["apb"], f"{label} ({_seeds(c.seeds)})", lw=2)
        for label, b in lines:
            _band(ax, b.steps, b.returns, BASELINE_COLORS.get(label, "tab:gray"),
                  f"{label} ({_seeds(b.returns.shape[1])})", "o-", ms=3)
        ax.set_xscale("symlog", linthresh=1000)
        # decades from 10^3 only: 10^2 would sit in the linear part, on top of 0
        ax.xaxis.set_major_locator(FixedLocator([0] + [10.0 ** e for e in range(3, 9)]))
        _decorate(ax, title, "environment steps on the OOD task (symlog)", "return")
    _save(fig, path)


def meta(panels, path):
    """panels: [(title, Curves over tasks)]"""
    fig, axes = _panels(len(panels))
    for ax, (title, c) in zip(axes, panels):
        _band(ax, c.steps, c.returns, "tab:blue", f"mean over {c.seeds} tasks", alpha=0.2)
        _decorate(ax, title, "environment steps per task", "evaluation return")
    _save(fig, path)


def bc_bars(groups, path):
    """groups: [(experiment, [(label, mean, ci95)])]"""
    fig, ax = plt.subplots(figsize=(1.8 + 1.8 * len(groups), 3.2))
    width = 0.38
    labels = [label for label, _, _ in groups[0][1]]
    for j, label in enumerate(labels):
        means = [bars[j][1] for _, bars in groups]
        cis = [0 if np.isnan(bars[j][2]) else bars[j][2] for _, bars in groups]
        ax.bar(np.arange(len(groups)) + (j - 0.5) * width, means, width, yerr=cis, capsize=3,
               label=label)
    ax.set_xticks(np.arange(len(groups)), [g for g, _ in groups], fontsize=8)
    ax.set_ylabel("return at H_eval (mean, 95% CI)", fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    _save(fig, path)
