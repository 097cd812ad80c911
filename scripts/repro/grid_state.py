"""The state of every unit of the grid: done / partial / missing from its files, stale when a
finished unit's backbone or expert changed since, blocked while a unit it needs is not done or
its backbone is refused for the experiment's preset."""
import os

import numpy as np

from . import backbones, rates, runner, store
from .machine import cpu_model, gemm_kernel, sha256

BASELINES = ("the Figure 5 baselines are not units of the grid yet (apb maml, apb pearl and "
             "apb varibad exist, and apb meta-dt without its stage-0 data)")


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
    states = {}
    for unit in units:
        if unit.kind == "baseline":
            states[unit.id] = store.State("not implemented", BASELINES)
            continue
        progress = runner.bc_progress(ctx.settings) if unit.kind == "bc" else store.work_progress
        s = store.classify(ctx.results_dir(unit), ctx.work_dir(unit),
                           stale_check(unit, ctx, hashes), progress)
        if s.state in ("missing", "partial"):
            waiting = [d for d in unit.deps if states.get(d, store.State("missing")).state != "done"]
            refused = (unit.method == "apb" and hashes(unit.backbone) is not None and
                       backbones.check(unit.backbone, unit.experiment, ctx.settings))
            if refused:
                s = store.State("blocked", "backbone refused: " + refused, s.progress)
            elif waiting:
                s = store.State("blocked", f"needs {', '.join(waiting)}" +
                                (f"; {s.detail}" if s.detail else ""), s.progress)
            elif (unit.kind == "meta" and s.state == "missing" and
                  os.path.exists(unit.backbone)):
                s = store.State("blocked", f"{os.path.relpath(unit.backbone)} exists without "
                                f"its results unit: import it (scripts/reproduce "
                                "import-backbone) or remove it")
        states[unit.id] = s
    return states


def cost_key(unit):
    """Units that cost the same: one experiment, one kind, frozen or trainable backbone."""
    flavour = "scratch" if unit.method == "scratch" else "frozen" if unit.kind == "adapt" else \
        unit.method
    return (unit.experiment.name, unit.kind, flavour)


def observed_minutes(ctx, units, states):
    """{cost_key: median wall minutes} of the finished units run on a machine like this one
    (same CPU model, kernel and cores) without a killed attempt: better than the calibration."""
    here = (cpu_model(), gemm_kernel(), os.cpu_count())
    walls = {}
    for u in units:
        if states[u.id].state != "done":
            continue
        r = store.read_unit_json(ctx.results_dir(u))
        if (r.get("cpu_model"), r.get("kernel"), r.get("cores")) == here and \
                not r.get("killed_attempts") and r.get("wall_s"):
            walls.setdefault(cost_key(u), []).append(r["wall_s"] / 60)
    return {k: float(np.median(v)) for k, v in walls.items()}


def remaining_minutes(unit, state, rate_table, settings, observed=None):
    if state.state not in ("missing", "partial", "blocked"):
        return None
    m = (observed or {}).get(cost_key(unit)) or rates.minutes(unit, rate_table, settings)
    if m is None:
        return None
    return round(m * (1 - state.progress), 1)
