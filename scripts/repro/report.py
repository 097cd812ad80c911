"""The reproduction section of docs/results.md, from results/ alone: the grid's status, the
meta-training runs, Figure 4 (APB vs TD3 from scratch), Figure 5 (the meta-RL baselines),
Figure 6 (BC) and Figure 7 (APB random init), with mean ± std over seeds and seeded 95%
bootstrap intervals of the differences, and the paper's claim judged in words for every
finished experiment."""
import os

import numpy as np

from . import plots, results_io, stats
from .grid import (BASELINES, META_DT, METHODS, PROTOCOLS, backbone_name, baseline_preset,
                   meta_dt_preset)

FIG5 = [(m, label) for m, (label, _, _) in BASELINES.items()] + [("meta-dt", META_DT)]

FIG = {"fig4": "repro_fig4.png", "fig4_both": "repro_fig4_both.png", "fig5": "repro_fig5.png",
       "fig6": "repro_fig6.png", "fig7": "repro_fig7.png", "meta": "repro_meta.png"}


def num(x, digits=1, sign=False):
    if x is None or np.isnan(x):
        return "–"
    x = round(float(x), digits) + 0.0  # no "-0.0"
    text = f"{x:+.{digits}f}" if sign else f"{x:.{digits}f}"
    return text.replace("-", "−")


def pm(values):
    """mean ± std over seeds; one seed's value alone (no spread to show)."""
    values = np.atleast_1d(np.asarray(values, float))
    if values.size == 1:
        return num(values[0])
    return f"{num(np.mean(values))} ± {num(np.std(values))}"


TASK_PARAM = {"cheetah-vel": "v = {}", "cheetah-dir": "cheetah-dir, direction {}",
              "ant-goal": "goal angle {}", "ant-dir": "direction angle {}",
              "hopper-rand-params": "α = {}", "walker-rand-params": "α = {}"}


def title(exp):
    """'cheetah-vel → v = −2.0': the meta-training family and the OOD task (apb.md §6)."""
    a, m = exp.adapt, exp.meta
    p = float(a["params"][0])
    text = num(p / np.pi, 2) + "π" if a["family"].startswith("ant") else num(p)
    return f"{m['family']} → " + TASK_PARAM.get(a["family"], a["family"] + " {}").format(text)


class ExperimentData:
    def __init__(self, results, exp):
        self.exp = exp
        self.curves = {(m, p): results_io.adaptation(results, exp.name, m, p)
                       for m in METHODS for p in PROTOCOLS}

    def seeds(self, method, protocol):
        c = self.curves[(method, protocol)]
        return c.seeds if c else 0

    def metrics(self, method, protocol):
        c = self.curves[(method, protocol)]
        return c.returns[-1], stats.auc(c.steps, c.returns)

    def better(self, method):
        """The protocol with the higher mean AUC (apb.md §4: each method's better variant)."""
        have = [p for p in PROTOCOLS if self.curves[(method, p)] and self.seeds(method, p) > 1]
        return max(have, key=lambda p: self.metrics(method, p)[1].mean()) if have else None

    def finished(self, seeds):
        return all(self.seeds(m, p) >= seeds for m in ("apb", "scratch") for p in PROTOCOLS)


def diff_cell(a, b):
    d, lo, hi = stats.bootstrap_diff(a, b)
    return f"{num(d, sign=True)} [{num(lo, sign=True)}, {num(hi, sign=True)}]", lo, hi


def comparison_rows(data, first, second, names):
    """Rows 'first - second' per protocol and for each method's better protocol."""
    rows, verdicts = [], {}
    pairs = [(p, p, f"{p} noise") for p in PROTOCOLS]
    bf, bs = data.better(first), data.better(second)
    if bf and bs:
        pairs.append((bf, bs, f"better protocol each ({names[0]}: {bf}, {names[1]}: {bs})"))
    for pf, ps, label in pairs:
        if data.seeds(first, pf) < 2 or data.seeds(second, ps) < 2:
            continue
        (fa, aa), (fb, ab) = data.metrics(first, pf), data.metrics(second, ps)
        cf, lo_f, hi_f = diff_cell(fa, fb)
        ca, lo_a, hi_a = diff_cell(aa, ab)
        vf = stats.verdict(lo_f, hi_f, *names)
        va = stats.verdict(lo_a, hi_a, *names)
        rows.append(f"| {label} | {cf} | {vf} | {ca} | {va} |")
        verdicts[label] = (lo_f, hi_f, lo_a, hi_a)
    return rows, verdicts


def claim(data, verdicts, seeds):
    key = next((k for k in verdicts if k.startswith("better")), None)
    if not data.finished(seeds) or key is None:
        have = {f"{m} {p}": data.seeds(m, p) for m in ("apb", "scratch") for p in PROTOCOLS}
        return ("**The paper's claim is not judged yet**: the experiment is not finished (" +
                ", ".join(f"{k} {v}/{seeds} seeds" for k, v in have.items()) + ").")
    lo_f, hi_f, lo_a, hi_a = verdicts[key]
    ahead = [n for n, lo in (("final return", lo_f), ("AUC", lo_a)) if lo > 0]
    behind = [n for n, hi in (("final return", hi_f), ("AUC", hi_a)) if hi < 0]
    if behind:
        word = f"**refuted**: TD3 from scratch is ahead, resolved in {' and '.join(behind)}"
    elif ahead:
        word = f"**reproduced**: APB is ahead, resolved in {' and '.join(ahead)}"
    else:
        word = ("**unresolved**: neither method is ahead by more than the seeds resolve "
                "(both intervals contain 0)")
    return (f"The paper's claim (APB ahead of TD3 from scratch at equal budget, marginally), "
            f"each method at its better protocol, {seeds} seeds: {word}.")


def method_table(data, methods):
    out = ["| method | protocol | seeds | final return (step {}) | AUC |", "|---|---|---|---|---|"]
    last = None
    for m in methods:
        for p in PROTOCOLS:
            c = data.curves[(m, p)]
            if c is None:
                out.append(f"| {METHODS[m][0]} | {p} | 0 | – | – |")
                continue
            last = int(c.steps[-1])
            final, auc = data.metrics(m, p)
            out.append(f"| {METHODS[m][0]} | {p} | {c.seeds} | {pm(final)} | {pm(auc)} |")
    out[0] = out[0].format(last if last is not None else "–")
    return out


def records_line(data):
    records = [r for c in data.curves.values() if c for r in c.records]
    commits = sorted({r["commit"] for r in records})
    machines = sorted({f"{r['cpu_model']}, {r['kernel']}, {r['cores']} cores" for r in records})
    wall = sum(r["wall_s"] for r in records) / 3600
    return (f"{len(records)} units, {wall:.1f} h of wall time; commit(s) {', '.join(commits)}; "
            f"{'; '.join(machines)}.")


def status_table(datas, results, seeds, experiments):
    out = ["| experiment | meta-training | APB | APB (random init) | TD3 from scratch | BC "
           "(expert, APB-BC, full) | baselines (Fig. 5) |", "|---|---|---|---|---|---|---|"]
    meta = results_io.meta_training(results)
    for d in datas:
        c = meta.get(backbone_name(experiments, d.exp))
        meta_cell = f"done ({int(c.steps[-1]):,} steps)" if c else "–"
        cells = [", ".join(f"{p} {d.seeds(k, p)}/{seeds}" for p in PROTOCOLS) for k in METHODS]
        bc = [("expert", results_io.expert(results, d.exp.name))] + [
            (mode, results_io.bc(results, d.exp.name, mode)) for mode in ("apb", "full")]
        bc_cell = ", ".join(f"{k} {'done' if v is not None else '–'}" for k, v in bc)
        base = [(m, results_io.baseline(results, d.exp.name, m)) for m, _ in FIG5]
        base_cell = ", ".join(f"{m} {len(b.records) if b else 0}" for m, b in base)
        out.append(f"| {d.exp.name} | {meta_cell} | " + " | ".join(cells) +
                   f" | {bc_cell} | {base_cell} |")
    return out


def fig5_section(datas, results, figures_dir):
    out, panels = [], []
    for d in datas:
        rows, lines = [], []
        for m, label in FIG5:
            b = results_io.baseline(results, d.exp.name, m)
            if b is None:
                continue
            lines.append((label, b))
            test = (f"{num(np.mean(b.before))} → {num(np.mean(b.after))} after "
                    f"{b.ood_steps:,} OOD steps" if b.ood_steps else "posterior, no gradient")
            budget = b.records[0].get("budget") or \
                f"{b.records[0].get('iterations', '?')} meta-iterations"
            # the test's last point that had spent no more OOD steps than APB's adaptation
            within = np.flatnonzero(b.steps <= int(d.exp.adapt["steps"]))
            at_apb = (f"{pm(b.returns[within[-1]])} ({int(b.steps[within[-1]]):,})"
                      if within.size else "–")
            rows.append(f"| {label} | {len(b.records)} | {pm(b.after)} | {at_apb} | {test} | "
                        f"{budget} |")
        if not rows:
            continue
        p = d.better("apb")
        apb = (f"APB ({p} noise) ends at {pm(d.metrics('apb', p)[0])} over {d.seeds('apb', p)} "
               "seeds" if p else "APB has no finished adaptation unit here yet")
        out += [f"#### {title(d.exp)} (`{d.exp.name}`)", "",
                "| method | seeds | OOD return at the end (mean ± std) | at APB's "
                f"{int(d.exp.adapt['steps']):,} OOD steps (steps spent before it) | test on "
                "the OOD task (mean over seeds) | budget (the presets say how it relates to the "
                "reference's) |",
                "|---|---|---|---|---|---|", *rows, "",
                f"For comparison: {apb}.", ""]
        panels.append((title(d.exp), (f"APB, {p}", d.curves[("apb", p)]) if p else None, lines))
    if not panels:
        return ["No baseline unit is finished yet."]
    plots.baselines(panels, os.path.join(figures_dir, FIG["fig5"]))
    return out + ["Figure 5 below: each baseline's test on the OOD task against the environment "
                  "steps it had spent there before each point (test-time gradient steps' batches; "
                  "earlier episodes, so a method's first episode sits at 0), next to APB's "
                  "adaptation curve at its better protocol; mean ± one std over seeds.", "",
                  f"![Figure 5: meta-RL baselines next to APB](figures/{FIG['fig5']})"]


def in_distribution_section(datas, results, window=10):
    """The MAML family's inner step on its meta-training tasks, per family it meta-trained on.
    A test unit that meta-trained again (its donor finished before results kept policies)
    repeats its donor's meta-training: a family's seed counts once, from the first experiment."""
    by_family = {}  # family -> method's label -> {seed: gains}, in the grid's order
    for d in datas:
        for m, label in FIG5:
            if BASELINES.get(m, ("", ""))[1] != "maml":
                continue
            for family, seed, *g in results_io.meta_train_gains(results, d.exp.name, m, window):
                by_family.setdefault(family, {}).setdefault(label, {}).setdefault(seed, g)
    rows = []
    for family, methods in by_family.items():
        for label, seeds in methods.items():
            gains = [seeds[s] for s in sorted(seeds)]
            windows = sorted({g[0] for g in gains})
            gains = [g[1:] for g in gains]
            cells = []
            for part in (0, 1):
                pre = np.mean([g[part][0] for g in gains])
                post = np.mean([g[part][1] for g in gains])
                each = ", ".join(num(g[part][1] - g[part][0], sign=True) for g in gains)
                cells.append(f"{num(pre)} → {num(post)} ({num(post - pre, sign=True)}; seeds: {each})")
            rows.append(f"| `{family}` | {label} | {len(gains)} | "
                        f"{', '.join(map(str, windows))} | {cells[0]} | {cells[1]} |")
    if not rows:
        return []
    return ["#### In distribution: one inner step on the meta-training tasks", "",
            "MAML, ANIL and CAVIA units that meta-trained (`meta_train.csv`): the mean return "
            "of each meta-iteration's rollouts on its fresh training tasks before and after "
            f"the inner step, averaged over the first and the last W meta-iterations (W = "
            f"{window}, or half the iterations of a shorter run) and over seeds, the gain "
            "(after − before) in brackets with each seed's. The levels move with the tasks "
            "drawn; the gain is what one adaptation step does in distribution. A seed is "
            "counted once under the family it meta-trained on, also when a test unit "
            "meta-trained it again (its donor finished before results kept policies).", "",
            "| meta-trained on | method | seeds | W | first W iterations | last W |",
            "|---|---|---|---|---|---|", *rows, ""]


# The original MAML's mean return over its 40 tasks after 0-3 test-time VPG steps of 20
# trajectories: cbfinn/maml_rl icml/icml_cheetah_results_maml.pkl and
# icml_cheetahdirec_results_maml.pkl (key task_avg_returns; maml_examples/test_maml_cheetah.py).
PUBLISHED_MAML = {"cheetah-vel": ("40 goals U(0, 2)", [-129.5, -78.6, -66.6, -60.8]),
                  "cheetah-dir": ("40 random directions", [-50.7, 293.2, 313.5, 315.7])}


def task_subsets(family, params):
    """(label, rows) of the test tasks: all of them, then the original's cheetah-vel range
    (goals below 2) or each cheetah-dir direction."""
    out = [(f"all {len(params)} " + ("goals" if family == "cheetah-vel" else "tasks"),
            np.ones(len(params), bool))]
    if family == "cheetah-vel":
        low = params < 2
        out.append((f"its {low.sum()} goals below 2", low))
    else:
        out += [(f"its {(params == d).sum()} tasks of direction {num(d, 0, sign=True)}", params == d)
                for d in np.unique(params)]
    return out


def maml_protocol_row(tasks, policy, means):
    """means: (K + 1,) the mean return after k = 0..K steps, or (seeds x (K + 1)) per seed."""
    m = np.atleast_2d(np.asarray(means, float))
    level = [pm(m[:, k]) if m.shape[0] > 1 else num(m[0, k]) for k in range(m.shape[1])]
    gain = [m[:, k] - m[:, 0] for k in (1, 3) if k < m.shape[1]]
    gain = [f"{num(g.mean(), sign=True)} ± {num(g.std())}" if len(g) > 1 else num(g[0], sign=True)
            for g in gain]
    pad = lambda cells, n: cells + ["–"] * (n - len(cells))  # noqa: E731
    return f"| {tasks} | {policy} | " + " | ".join(pad(level, 4) + pad(gain, 2)) + " |"


def maml_protocol_section(results):
    """The checks of scripts/maml_in_distribution --keep next to the original MAML's."""
    order = [m for m, _ in FIG5]
    checks = sorted(results_io.in_distribution(results),
                    key=lambda c: (c.family, order.index(c.variant), c.seed))
    if not checks:
        return []
    rows = []
    families = [f for f in PUBLISHED_MAML if any(c.family == f for c in checks)]
    for family in families + sorted({c.family for c in checks} - set(families)):
        if family in PUBLISHED_MAML:
            tasks, means = PUBLISHED_MAML[family]
            rows.append(maml_protocol_row(f"{family}, {tasks}", "original MAML (published)", means))
        for variant in [v for v in order if any(c.variant == v for c in checks)]:
            mine = [c for c in checks if (c.family, c.variant) == (family, variant)]
            label = BASELINES[variant][0]
            for c in mine:
                its = f"{c.iterations} meta-iterations" if c.iterations else "meta-iterations ?"
                for name, rows_of in task_subsets(family, c.params):
                    rows.append(maml_protocol_row(f"{family}, {name}",
                                                  f"{label} seed {c.seed} ({its})",
                                                  c.returns[rows_of].mean(axis=0)))
            if len(mine) > 1 and len({c.returns.shape for c in mine}) == 1:
                rows.append(maml_protocol_row(f"{family}, all tasks",
                                              f"{label}, {len(mine)} seeds (mean ± std)",
                                              [c.returns.mean(axis=0) for c in mine]))
    return ["#### In distribution: the original MAML's test protocol", "",
            "`scripts/maml_in_distribution --keep` (files in `results/in-distribution/`): a "
            "policy meta-trained on the family's own distribution takes 3 test-time VPG steps of "
            "20 trajectories on 40 tasks at the preset's test lr, as the original MAML's "
            "`maml_examples/test_maml_cheetah.py` does (it halves its lr after the first step); "
            "cheetah-vel tests the grid unit's `policy.h5` on 40 goals at the midpoints of 40 "
            "equal bins of our training range [0, 3], cheetah-dir meta-trains apart and tests 20 "
            "tasks of each direction. Mean return over the tasks after k steps; the original's "
            "rows are the means of its published results (cbfinn/maml_rl `icml/*_maml.pkl`). "
            "The reward functions are not the same code (apb.md §6): compare gains, not levels.",
            "", "| tasks | policy | k = 0 | 1 | 2 | 3 | gain after 1 step | after 3 |",
            "|---|---|---|---|---|---|---|---|", *rows, ""]


def pearl_in_distribution_section(results):
    """The checks of scripts/pearl_in_distribution --keep: PEARL on its training range."""
    checks = results_io.pearl_in_distribution(results)
    if not checks:
        return []
    episodes = max(r.shape[1] for _, _, r in checks)
    rows = [f"| {seed} | {s:,} | " + " | ".join(num(x) for x in r) + " |"
            for seed, steps, returns in checks for s, r in zip(steps, returns)]
    return ["#### In distribution: PEARL on its training range", "",
            "`scripts/pearl_in_distribution --keep` (files in `results/in-distribution/`): "
            "the grid unit's actor and encoder, as its run wrote them at its evaluations "
            "(`scripts/snapshot_policies` beside the run; the last is the unit's `policy.h5`), "
            "tested as "
            "oyster's meta-test on 40 goal velocities at the midpoints of 40 equal bins of "
            "the training range [0, 3]: the preset's episodes per goal, the first two with z "
            "from the prior, the later ones from the posterior of the goal's context so far, "
            "deterministic actions, no gradient steps. Mean return over the goals of each "
            "episode against the environment steps of meta-training behind the policy; "
            "oyster's metric is the last episode's. No published PEARL curve could be read "
            "here (baselines.md §5.4), so there is no reference row.", "",
            "| seed | meta-training env steps | " +
            " | ".join(f"episode {e + 1}" + (" (prior z)" if e < 2 else " (posterior)")
                       for e in range(episodes)) + " |",
            "|---|---|" + "---|" * episodes, *rows, ""]


def not_in_grid(experiments):
    """The sentence on what of Figure 5 the grid does not run, one clause per baseline."""
    groups = {}  # baselines of one preset folder left out on the same experiments: one clause
    for m, (label, command, suffix) in BASELINES.items():
        names = tuple(e.name for e in experiments if not baseline_preset(m, e.name))
        if names:
            groups.setdefault((command, suffix, names), []).append(label)
    clauses = [f"{', '.join(labels)} on {', '.join(f'`{n}`' for n in names)} (no "
               f"data/presets/{command}/<experiment>{suffix}.toml)"
               for (command, suffix, names), labels in groups.items()]
    names = [e.name for e in experiments if not meta_dt_preset(backbone_name(experiments, e))]
    if names:
        clauses.append(f"{META_DT} on {', '.join(f'`{n}`' for n in names)} (their training "
                       "families are not among the grid's Meta-DT families)")
    return ("Not in the grid: " + "; ".join(clauses) + "." if clauses else
            "Every baseline is a unit of the grid on every experiment.")


def meta_section(results, figures_dir):
    meta = results_io.meta_training(results)
    if not meta:
        return ["No meta-training unit is finished yet."]
    out = ["| backbone | tasks × steps | final mean return over the tasks (± std) | wall time "
           "| commit | CPU, kernel |", "|---|---|---|---|---|---|"]
    panels = []
    for name, c in meta.items():
        r = c.records[0]
        out.append(f"| `data/backbones/{name}.h5` | {c.seeds} × {int(c.steps[-1]):,} | "
                   f"{pm(c.returns[-1])} | {r['wall_s'] / 60:.0f} min | {r['commit']} | "
                   f"{r['cpu_model']}, {r['kernel']} |")
        panels.append((f"meta-training {name}", c))
    plots.meta(panels, os.path.join(figures_dir, FIG["meta"]))
    out += ["", f"![meta-training curves](figures/{FIG['meta']})"]
    return out


def fig4_section(datas, figures_dir, seeds):
    out, best, both = [], [], []
    for d in datas:
        if not any(d.curves[(m, p)] for m in ("apb", "scratch") for p in PROTOCOLS):
            continue
        out += [f"#### {title(d.exp)} (`{d.exp.name}`)", ""] + method_table(d, ("apb", "scratch"))
        rows, verdicts = comparison_rows(d, "apb", "scratch", ("APB", "TD3"))
        if rows:
            out += ["", "| APB − TD3 from scratch | final return, 95% bootstrap CI | | AUC, 95% "
                    "bootstrap CI | |", "|---|---|---|---|---|"] + rows
        out += ["", claim(d, verdicts, seeds), "", records_line(d), ""]
        bf, bs = d.better("apb"), d.better("scratch")
        # a method with no finished unit yet has no better protocol (None) and no line
        best.append((title(d.exp), [(f"{label}, {p}", m, p, d.curves[(m, p)])
                                    for label, m, p in (("APB", "apb", bf), ("TD3", "scratch", bs))
                                    if p]))
        both.append((title(d.exp), [(f"{METHODS[m][0]}, {p}", m, p, d.curves[(m, p)])
                                    for m in ("apb", "scratch") for p in PROTOCOLS
                                    if d.curves[(m, p)]]))
    if not best:
        return ["No adaptation unit is finished yet."]
    plots.curves(best, os.path.join(figures_dir, FIG["fig4"]))
    plots.curves(both, os.path.join(figures_dir, FIG["fig4_both"]))
    return out + [f"![Figure 4: each method at its better protocol](figures/{FIG['fig4']})", "",
                  f"![Figure 4, both protocols](figures/{FIG['fig4_both']})"]


def fig6_section(datas, results, figures_dir):
    out = ["| experiment | seeds | APB-BC (mean, 95% CI) | full model | APB-BC − full, 95% "
           "bootstrap CI | | final training MSE (APB-BC; full) |", "|---|---|---|---|---|---|---|"]
    groups, claims = [], []
    for d in datas:
        apb, full = (results_io.bc(results, d.exp.name, m) for m in ("apb", "full"))
        if apb is None or full is None:
            continue
        (ma, ca), (mf, cf) = stats.mean_ci95(apb[0]), stats.mean_ci95(full[0])
        cell, lo, hi = diff_cell(apb[0], full[0])
        out.append(f"| {title(d.exp)} | {len(apb[0])}, {len(full[0])} | {num(ma, 2)} ± "
                   f"{num(ca, 2)} | {num(mf, 2)} ± {num(cf, 2)} | {cell} | "
                   f"{stats.verdict(lo, hi, 'APB-BC', 'full model')} | "
                   f"{num(np.min(apb[1]), 3)}–{num(np.max(apb[1]), 3)}; "
                   f"{num(np.min(full[1]), 3)}–{num(np.max(full[1]), 3)} |")
        groups.append((d.exp.name, [("APB-BC", ma, ca), ("full model", mf, cf)]))
        claims.append(bc_claim(title(d.exp), lo, hi, min(len(apb[0]), len(full[0]))))
    if not groups:
        return ["No behaviour-cloning unit is finished yet."]
    plots.bc_bars(groups, os.path.join(figures_dir, FIG["fig6"]))
    return out + [""] + claims + ["", f"![Figure 6: behaviour cloning](figures/{FIG['fig6']})"]


def bc_claim(exp_title, lo, hi, seeds):
    """The paper's BC claim (apb.md §11, claim 3) judged in words from the difference interval."""
    if lo > 0:
        word = "**reproduced**: APB-BC is ahead, resolved"
    elif hi < 0:
        word = "**refuted**: the full model is ahead, resolved"
    else:
        word = "**unresolved**: the interval contains 0"
    return (f"- {exp_title}: the paper's claim (APB-BC generalises beyond the demonstrations' "
            f"horizon better than a full model), {seeds} seeds each: {word}.")


def fig7_section(datas, figures_dir):
    out, panels = [], []
    for d in datas:
        if not any(d.curves[("random", p)] for p in PROTOCOLS):
            continue
        out += [f"#### {title(d.exp)} (`{d.exp.name}`)", ""] + method_table(d, ("random",))
        for other, name in (("scratch", "TD3"), ("apb", "APB")):
            rows, _ = comparison_rows(d, "random", other, ("APB (random init)", name))
            if rows:
                out += ["", f"| APB (random init) − {name} | final return, 95% bootstrap CI | |"
                        " AUC, 95% bootstrap CI | |", "|---|---|---|---|---|"] + rows
        out.append("")
        lines = []
        for m in ("random", "apb", "scratch"):
            p = d.better(m)
            if p:
                lines.append((f"{METHODS[m][0]}, {p}", m, p, d.curves[(m, p)]))
        panels.append((title(d.exp), lines))
    if not panels:
        return ["No APB (random init) unit is finished yet."]
    plots.curves(panels, os.path.join(figures_dir, FIG["fig7"]))
    return out + [f"![Figure 7: APB (random init)](figures/{FIG['fig7']})"]


def build(results, experiments, settings, figures_dir):
    """The markdown of the section; writes the figures into figures_dir."""
    os.makedirs(figures_dir, exist_ok=True)
    for stale in FIG.values():  # a figure without data must not survive from an earlier run
        if os.path.exists(os.path.join(figures_dir, stale)):
            os.remove(os.path.join(figures_dir, stale))
    datas = [ExperimentData(results, e) for e in experiments]
    seeds = settings.seeds
    md = ["### Status of the grid", "", *status_table(datas, results, seeds, experiments), "",
          "### Meta-training", "", *meta_section(results, figures_dir), "",
          "### Figure 4: APB vs TD3 from scratch", "",
          "Mean ± std over seeds; final return at the last evaluation, AUC = mean return over "
          "training. Differences: mean over seeds of one method minus the other's, with a 95% "
          f"percentile bootstrap interval ({stats.BOOTSTRAP_RESAMPLES} resamples of each "
          f"method's seeds, seed {stats.BOOTSTRAP_SEED}); *resolved* when it excludes 0. The "
          "better protocol of a method is the one with the higher mean AUC.", "",
          *fig4_section(datas, figures_dir, seeds), "",
          "### Figure 5: meta-RL baselines", "",
          "Units `<experiment>/<baseline>/seed<S>` at their presets' budgets "
          "(`data/presets/maml/`, `data/presets/pearl/*-reduced.toml`, "
          "`data/presets/varibad/*-ood.toml`): MAML-TRPO, ANIL and CAVIA are meta-trained and "
          "then take their test-time gradient steps on the OOD task (the test column: before "
          "the first step → after the last); PEARL and VariBAD keep their weights and infer the "
          "OOD task from consecutive episodes on it (the test column: the first episode → the "
          "last, at the last evaluation; VariBAD's iterations are meta-episodes); Meta-DT "
          "(`data/presets/meta_dt/`, datasets of the reduced SAC budget: unit "
          "`meta-dt-data/<family>`) is trained offline on its family's datasets, at the "
          "presets' reduced budget of its two stages, and runs "
          "successive episodes on the OOD task, the first zero-shot, the others prompted by "
          "its own earlier ones (the test column: the first → the last). "
          f"{not_in_grid(experiments)}", "", *fig5_section(datas, results, figures_dir), "",
          *in_distribution_section(datas, results), *maml_protocol_section(results),
          *pearl_in_distribution_section(results),
          "### Figure 6: behaviour cloning", "",
          "Per seed the mean return of its evaluation episodes at H_eval; mean over seeds with "
          "a Student-t 95% interval, the difference with the bootstrap interval as above.", "",
          *fig6_section(datas, results, figures_dir), "",
          "### Figure 7: APB (random init)", "", *fig7_section(datas, figures_dir)]
    return "\n".join(md) + "\n"
