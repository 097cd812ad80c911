"""The state of every unit of the grid: done / partial / missing from its files, stale when a
finished unit's backbone, expert, preset or datasets changed since, blocked while a unit it
needs is not done or its backbone is refused for the experiment's preset, "datasets gone" for a
finished Meta-DT data unit whose datasets (not committed) are not in its work dir."""
import dataclasses
import os

import numpy as np

from . import backbones, commands, meta_dt, rates, runner, store
from .machine import cpu_model, gemm_kernel, sha256


class Hashes:
    """sha256 of input files, computed once per process."""

    def __init__(self):
        self.cache = {}

    def __call__(self, path):
        if path not in self.cache:
            self.cache[path] = sha256(path) if os.path.exists(path) else None
        return self.cache[path]


def _changed(record, key, path, hashes):
    want = record.get(key, {}).get("sha256")
    have = hashes(path)
    if have is None:
        return f"{os.path.relpath(path)} is missing (restore it, or remove the unit to redo it)"
    if want != have:
        return (f"made with another {key} than the current {os.path.relpath(path)} (remove "
                "the unit to redo it)")
    return None


def stale_check(unit, ctx, hashes):
    def check(record):
        if unit.kind == "meta":
            if hashes(unit.backbone) is None:
                return _changed(record, "backbone", unit.backbone, hashes)
            return (backbones.check(unit.backbone, unit.experiment, ctx.settings) or
                    _changed(record, "backbone", unit.backbone, hashes))
        if unit.kind == "expert":
            return _changed(record, "expert", unit.expert_file, hashes)
        if unit.kind == "baseline":
            reason = _changed(record, "preset_file", unit.preset_file, hashes)
            if reason is None and "meta_trained_by" in record:  # the policy it tested
                policy = os.path.join(ctx.results, record["meta_trained_by"], runner.KEPT_POLICY)
                reason = _changed(record, "policy", policy, hashes)
            return reason
        if unit.kind in ("meta-dt-data", "meta-dt"):
            return meta_dt.stale_reason(ctx, unit, record,
                                        lambda r, k, p: _changed(r, k, p, hashes))
        reason = None
        if unit.kind == "bc":
            reason = _changed(record, "expert", unit.expert_file, hashes)
        if reason is None and unit.method == "apb":
            reason = _changed(record, "backbone", unit.backbone, hashes)
        return reason
    return check


def unit_states(ctx, units, hashes=None):
    """{unit id: store.State} for `units` in order (dependencies come first in the grid)."""
    hashes = hashes or Hashes()
    states, trains = {}, {}  # trains: the first meta-dt unit of each (family, seed)
    for unit in units:
        if unit.kind == "slot":
            states[unit.id] = store.State("not implemented", unit.detail)
            continue
        progress = {"bc": runner.bc_progress(ctx.settings),
                    "meta-dt-data": meta_dt.data_progress}.get(unit.kind, store.work_progress)
        s = store.classify(ctx.results_dir(unit), ctx.work_dir(unit),
                           stale_check(unit, ctx, hashes), progress)
        if unit.kind == "meta-dt-data" and s.state == "done":
            gone = meta_dt.datasets_gone(ctx, unit, store.read_unit_json(ctx.results_dir(unit)))
            medium = gone and meta_dt.kept_medium(ctx, unit)
            if gone:  # with a kept medium.h5 only the roll-out is left (its SAC stage "done")
                how = (f"rolls them out again from {commands.rel(medium)}" if medium else
                       "regenerates them (and replaces its results folder)")
                done = 0.0 if medium else meta_dt.data_progress(ctx.work_dir(unit))
                s = store.State("datasets gone", f"{gone}: the datasets are not committed; run "
                                f"{how}", done, stages={"sac": 1.0} if medium else {})
        if unit.kind == "meta-dt" and s.state in ("missing", "partial"):
            s.stages = meta_dt.stage_progress(ctx, unit)
            if s.state == "missing" and any(s.stages.values()):
                s = store.State("partial", f"stages 1-2 of seed {unit.seed} in "
                                f"{commands.rel(meta_dt.stage_dir(ctx, unit, ''))}: " +
                                ", ".join(f"{k} {v:.0%}" for k, v in s.stages.items()),
                                stages=s.stages)
            first = trains.setdefault((unit.family, unit.seed), unit.id)
            if first != unit.id and states[first].state != "done":  # it trains them first
                s.stages = {k: 1.0 for k in s.stages}  # (for the estimate alone)
                s.detail = "; ".join(filter(None, [s.detail, f"stages 1-2 come from {first}"]))
        if s.state in ("missing", "partial") and unit.meta_trained_by and \
                states[unit.meta_trained_by].state == "done" and not runner.donor_policy(ctx, unit):
            s.full_run = True
            s.detail = "; ".join(filter(None, [s.detail, f"meta-trains in full: "
                                               f"{unit.meta_trained_by} finished before results "
                                               "kept its policy"]))
        if s.state in ("missing", "partial"):
            waiting = [f"{d} ({states[d].state})" if d in states else d for d in unit.deps
                       if states.get(d, store.State("missing")).state != "done"]
            refused = (unit.method == "apb" and hashes(unit.backbone) is not None and
                       backbones.check(unit.backbone, unit.experiment, ctx.settings))
            if refused:
                s = store.State("blocked", "backbone refused: " + refused, s.progress, s.stages)
            elif waiting:
                s = store.State("blocked", f"needs {', '.join(waiting)}" +
                                (f"; {s.detail}" if s.detail else ""), s.progress, s.stages)
            elif (unit.kind == "meta" and s.state == "missing" and
                  os.path.exists(unit.backbone)):
                s = store.State("blocked", f"{os.path.relpath(unit.backbone)} exists without "
                                f"its results unit: import it (scripts/reproduce "
                                "import-backbone) or remove it")
        states[unit.id] = s
    return states


def cost_key(unit, test_only=None):
    """Units that cost the same: one experiment, one kind, frozen or trainable backbone, a
    baseline's whole run or only its test of another unit's meta-training (`test_only`: the
    finished unit's record; by default the grid's plan)."""
    flavour = "scratch" if unit.method == "scratch" else "frozen" if unit.kind == "adapt" else \
        unit.method
    if unit.meta_trained_by if test_only is None else test_only:
        flavour += " test"
    return (unit.experiment.name, unit.kind, flavour)


def observed_minutes(ctx, units, states):
    """{cost_key: median wall minutes} of the finished units run on a machine like this one
    (same CPU model, kernel and cores) without a killed attempt: better than the calibration."""
    here = (cpu_model(), gemm_kernel(ctx.binary), os.cpu_count())
    walls = {}
    for u in units:
        if states[u.id].state != "done" or u.kind == "meta-dt":  # its stages may be shared
            continue
        r = store.read_unit_json(ctx.results_dir(u))
        if (r.get("cpu_model"), r.get("kernel"), r.get("cores")) == here and \
                not r.get("killed_attempts") and r.get("wall_s"):
            walls.setdefault(cost_key(u, "meta_trained_by" in r), []).append(r["wall_s"] / 60)
    return {k: float(np.median(v)) for k, v in walls.items()}


UNFINISHED = ("missing", "partial", "running", "blocked", "datasets gone")


def running_state(ctx, unit, state, since):
    """`state` of a unit that a run is running now: where its log says it is (its estimate
    counts from there; a Meta-DT unit's, from its stages) and the checkpoint a stop would
    resume from."""
    work = ctx.work_dir(unit)
    at, saved = store.logged_progress(work), store.checkpoint_step(work)
    where = f"step {at[0]} of {at[1]} ({at[0] / at[1]:.0%})" if at else "starting"
    kept = f"its checkpoint at step {saved}" if saved is not None else "no checkpoint yet"
    progress = at[0] / at[1] if at and unit.kind != "meta-dt" else state.progress
    return dataclasses.replace(state, state="running", progress=progress,
                               detail=f"since {since}: {where}, {kept}")


def remaining_minutes(unit, state, rate_table, settings, observed=None):
    if state.state not in UNFINISHED:
        return None
    if unit.kind == "meta-dt" or state.stages:  # what is left of its stages (those of its
        return rates.minutes(unit, rate_table, settings, state.stages)  # seed may be done)
    if state.full_run:  # planned as a test of another unit's policy, which is not kept
        unit = dataclasses.replace(unit, meta_trained_by="")
    m = (observed or {}).get(cost_key(unit)) or rates.minutes(unit, rate_table, settings)
    if m is None:
        return None
    return round(m * (1 - state.progress), 1)
