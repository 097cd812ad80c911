"""The figures of docs/results.md's reproduction section, in the style of the paper's figures:
learning curves (mean ± one std over seeds) one panel per experiment, and BC bars with 95%
intervals."""
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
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


def curves(panels, path, xlabel="environment steps on the OOD task"):
    """panels: [(title, [(label, method, protocol, Curves)])]"""
    fig, axes = _panels(len(panels))
    for ax, (title, lines) in zip(axes, panels):
        for label, method, protocol, c in lines:
            m, s = c.returns.mean(axis=1), c.returns.std(axis=1)
            ax.plot(c.steps, m, STYLES.get(protocol, "-"), color=COLORS.get(method),
                    label=f"{label} ({c.seeds} seeds)")
            ax.fill_between(c.steps, m - s, m + s, alpha=0.15, color=COLORS.get(method))
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel("evaluation return", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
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
            m, s = c.returns.mean(axis=1), c.returns.std(axis=1)
            ax.plot(c.steps, m, color=COLORS["apb"], lw=2, label=f"{label} ({c.seeds} seeds)")
            ax.fill_between(c.steps, m - s, m + s, alpha=0.15, color=COLORS["apb"])
        for label, b in lines:
            m, s = b.returns.mean(axis=1), b.returns.std(axis=1)
            color = BASELINE_COLORS.get(label, "tab:gray")
            ax.plot(b.steps, m, "o-", ms=3, color=color,
                    label=f"{label} ({b.returns.shape[1]} seeds)")
            ax.fill_between(b.steps, m - s, m + s, alpha=0.15, color=color)
        ax.set_xscale("symlog", linthresh=1000)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("environment steps on the OOD task (symlog)", fontsize=8)
        ax.set_ylabel("return", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    _save(fig, path)


def meta(panels, path):
    """panels: [(title, Curves over tasks)]"""
    fig, axes = _panels(len(panels))
    for ax, (title, c) in zip(axes, panels):
        m, s = c.returns.mean(axis=1), c.returns.std(axis=1)
        ax.plot(c.steps, m, color="tab:blue", label=f"mean over {c.seeds} tasks")
        ax.fill_between(c.steps, m - s, m + s, alpha=0.2, color="tab:blue")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("environment steps per task", fontsize=8)
        ax.set_ylabel("evaluation return", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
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
