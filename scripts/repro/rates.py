"""Measured rates of this machine (a few seconds of each kind of unit per robot), cached in
results/calibration/<machine key>.json, and the minutes a unit needs from them. Another CPU,
kernel or core count has another key, so it calibrates afresh."""
import json
import math
import os
import shutil
import tempfile
import time

from . import commands, runner
from .grid import EPISODE_STEPS
from .machine import ReproError, cpu_model, gemm_kernel, load_average, machine_key

META_UPDATES, ADAPT_UPDATES, TD3_UPDATES = 60, 50, 100
START_STEPS = 300  # random steps before the first update (more than a minibatch)
BC_SHORT, BC_LONG = 20, 100
COLLECT_TRANSITIONS = 1000
SAC_UPDATES = 30           # Meta-DT's stage 0: lockstep SAC steps after the random ones
MDT_UPDATES = {"world-model": (50, 150), "train": (20, 60)}  # two runs of each stage
PEARL_TRAIN_STEPS = (20, 60)  # apb pearl's updates per iteration in its two short runs


def path(ctx):
    """The calibration file of this machine and of the kernel ctx's binary runs."""
    return os.path.join(ctx.results, "calibration", machine_key(ctx.binary) + ".json")


def load(ctx):
    p = path(ctx)
    if not os.path.exists(p):
        return {}
    with open(p) as f:
        return json.load(f).get("robots", {})


def _timed(ctx, args, log):
    rc, wall = runner.run_apb(ctx, args, log)
    if rc != 0:
        raise ReproError(f"calibration: apb {args[0]} failed (exit {rc}); see {log}")
    return wall


def _timing(ctx, args, log):
    _timed(ctx, args, log)
    return runner.parse_timing(runner.last_line(log, "time:"))


def _learning_rates(t, updates, sim_steps, eval_steps):
    return {"updates_per_s": updates / max(t["learning"], 1e-6),
            "sim_steps_per_s": sim_steps / max(t["simulation"], 1e-6),
            "eval_steps_per_s": eval_steps / max(t["evaluation"], 1e-6)}


def calibrate_robot(ctx, exp, tmp):
    """Short runs of every kind of unit on `exp`'s robot; rates in steps or updates per second
    (meta: lockstep steps of all tasks; adapt: learner-updates over all learners)."""
    s, out, log = ctx.settings, {}, os.path.join(tmp, "calibration.log")
    preset = commands.preset_arg(exp)
    quick = ["--eval-episodes", "1", "--checkpoint-every", "0", "--threads", "0"]
    n, start = s.meta_tasks, START_STEPS
    t = _timing(ctx, ["meta-train", "--preset", preset, "--tasks", str(n), "--steps",
                      str(start + META_UPDATES), "--start-steps", str(start), "--eval-every",
                      str(10 ** 9), *quick, "--out", f"{tmp}/meta"], log)
    out["meta"] = _learning_rates(t, META_UPDATES, start + META_UPDATES, 2 * EPISODE_STEPS)
    block = int(exp.adapt["block_episodes"]) * EPISODE_STEPS
    k = s.group_size
    for mode, flag in (("adapt_frozen", "--random-backbone"), ("adapt_scratch", "--scratch")):
        t = _timing(ctx, ["adapt", flag, "--preset", preset, "--seeds", str(k), "--steps",
                          str(block), "--set", f"block_updates={ADAPT_UPDATES}",
                          "--eval-every", str(block), *quick, "--out", f"{tmp}/{mode}"], log)
        out[mode] = _learning_rates(t, k * ADAPT_UPDATES, k * block, 2 * k * EPISODE_STEPS)
    a = exp.adapt
    expert = list(s.expert)
    batch = ["--batch", commands.flag_value(expert, "--batch")] if "--batch" in expert else []
    t = _timing(ctx, ["td3", "--family", a["family"], "--param", repr(float(a["params"][0])),
                      "--seeds", "1", "--steps", str(start + TD3_UPDATES), "--start-steps",
                      str(start), "--eval-every", str(10 ** 9), *batch, *quick, "--out",
                      f"{tmp}/td3"], log)
    out["expert"] = _learning_rates(t, TD3_UPDATES, start + TD3_UPDATES, 2 * EPISODE_STEPS)
    wall = _timed(ctx, ["collect", "--policy", f"{tmp}/td3/policy.h5", "--transitions",
                        str(COLLECT_TRANSITIONS), "--horizon", str(s.bc_demo_horizon), "--seed",
                        "1", "--out", f"{tmp}/demos.h5"], log)
    out["collect"] = {"transitions_per_s": COLLECT_TRANSITIONS / wall}
    for mode in ("apb", "full"):
        walls = []
        for updates in (BC_SHORT, BC_LONG):
            backbone = ["--backbone", f"{tmp}/meta/backbone.h5"] if mode == "apb" else []
            extra = [x for x in s.bc_extra]
            if "--updates" in extra:
                i = extra.index("--updates")
                del extra[i:i + 2]
            walls.append(_timed(ctx, ["bc", "--demos", f"{tmp}/demos.h5", "--mode", mode,
                                      *backbone, "--eval-horizon", str(s.bc_eval_horizon),
                                      *extra, "--updates", str(updates), "--out",
                                      f"{tmp}/bc-{mode}-{updates}"], log))
        per = max(walls[1] - walls[0], 1e-6) / (BC_LONG - BC_SHORT)
        out[f"bc_{mode}"] = {"s_per_update": per, "s_fixed": max(walls[0] - BC_SHORT * per, 0)}
    return out


def missing_baselines(cached, exp, units):
    """The baselines among `units` on `exp` that the robot's calibration lacks, one unit each."""
    have = cached.get(exp.robot, {}).get("baselines", {})
    first = {}
    for u in units:
        if u.kind == "baseline" and u.experiment is exp and u.method not in have:
            first.setdefault(u.method, u)
    return list(first.values())


def iteration_rates(wall_1, wall_2):
    """Seconds per iteration and fixed seconds from the walls of 1 and of 2 iterations."""
    per = max(wall_2 - wall_1, 1e-6)
    return {"s_per_iteration": per, "s_fixed": max(wall_1 - per, 0.0)}


def pearl_rates(wall_1, wall_1_long, wall_2, steps, preset_steps):
    """apb pearl's rates at its preset's `preset_steps` updates per iteration, from 1 iteration
    at steps[0] and at steps[1] updates and 2 iterations at steps[0]: the updates' share of an
    iteration grows with their number, the collection's does not."""
    per_update = max(wall_1_long - wall_1, 1e-6) / (steps[1] - steps[0])
    r = iteration_rates(wall_1, wall_2)
    r["s_per_iteration"] += (preset_steps - steps[0]) * per_update
    return r


def calibrate_baselines(ctx, baseline_units, tmp):
    """Per baseline unit (one per baseline): the wall of one and of two meta-iterations at its
    preset, as seconds per iteration and fixed seconds (start-up, the first collection, apb
    maml's test on the OOD task). An apb pearl iteration runs thousands of updates (a quarter
    of an hour on a slow CPU), so it runs a few and scales them to its preset's count."""
    out, log = {}, os.path.join(tmp, "baselines.log")
    for unit in baseline_units:
        load = load_average()

        def wall(n, updates=None):
            extra = ["--set", f"train_steps={updates}"] if updates else []
            return _timed(ctx, commands.baseline(unit, ctx.settings,
                                                 f"{tmp}/{unit.method}-{n}-{updates or 0}",
                                                 iterations=n)
                          + ["--checkpoint-every", "0", *extra], log)
        short, long = PEARL_TRAIN_STEPS
        preset_steps = (int(commands._preset(unit)["train_steps"])
                        if commands.BASELINES[unit.method][1] == "pearl" else 0)
        if preset_steps <= long:  # its whole iterations cost no more than the short ones
            out[unit.method] = iteration_rates(wall(1), wall(2))
        else:
            out[unit.method] = pearl_rates(wall(1, short), wall(1, long), wall(2, short),
                                           PEARL_TRAIN_STEPS, preset_steps)
        out[unit.method]["load_before"] = load
    return out


def missing_meta_dt(cached, exp, units):
    """The Meta-DT data units among `units` of `exp`'s robot whose family the robot's
    calibration lacks, one per family."""
    have = cached.get(exp.robot, {}).get("meta_dt", {})
    first = {}
    for u in units:
        if u.kind == "meta-dt-data" and u.experiment.robot == exp.robot and u.family not in have:
            first.setdefault(u.family, u)
    return list(first.values())


def calibrate_meta_dt(ctx, data_units, tmp):
    """Per Meta-DT family at its preset's sizes: stage 0 with SAC_UPDATES lockstep steps and one
    episode per dataset (the SAC rates from its timing line; the datasets' transitions per
    second from the rest of its wall), stages 1 and 2 at two budgets each (seconds per update
    and fixed), and one test episode."""
    out, log = {}, os.path.join(tmp, "meta_dt.log")
    for unit in data_units:
        load = load_average()
        preset = commands.rel(unit.preset_file)
        c = commands._preset(unit)["collect"]
        _, tasks, _, _, _ = commands.meta_dt_budget(unit)
        steps, horizon = START_STEPS + SAC_UPDATES, int(c.get("horizon", EPISODE_STEPS))
        s0 = f"{tmp}/{unit.family}-s0"
        wall = _timed(ctx, ["meta-dt", "collect", "--preset", preset, "--sac-steps", str(steps),
                            "--set", f"start_steps={START_STEPS}", "--set",
                            f"checkpoint_every={steps}", "--set", "episodes=1",
                            "--checkpoint-every", "0", "--out", s0], log)
        t = runner.parse_timing(runner.last_line(log, "time:"))
        r = {"sac": _learning_rates(t, tasks * SAC_UPDATES, tasks * steps, 2 * tasks * int(
            c.get("eval_episodes", 5)) * EPISODE_STEPS),
             "data_transitions_per_s": tasks * horizon / max(wall - t["wall"], 1e-6)}
        wm = ""
        for stage, budgets in MDT_UPDATES.items():
            walls = []
            for n in budgets:
                out_dir = f"{tmp}/{unit.family}-{stage}-{n}"
                extra = ["--world-model", wm] if stage == "train" else []
                walls.append(_timed(ctx, ["meta-dt", stage, "--preset", preset, "--data",
                                          f"{s0}/data", *extra, "--updates", str(n),
                                          "--eval-every", str(n), "--checkpoint-every", "0",
                                          "--out", out_dir], log))
                wm = wm or f"{out_dir}/world_model.h5"
            per = max(walls[1] - walls[0], 1e-6) / (budgets[1] - budgets[0])
            r[stage] = {"s_per_update": per, "s_fixed": max(walls[0] - budgets[0] * per, 0.0)}
        r["test"] = {"s_per_episode": _timed(ctx, [  # any task of the family: a rate
            "meta-dt", "test", "--preset", preset, "--policy",
            f"{tmp}/{unit.family}-train-{MDT_UPDATES['train'][1]}/policy.h5", "--world-model", wm,
            "--family", c["family"], "--param", "0.5", "--episodes", "1", "--horizon",
            str(EPISODE_STEPS), "--out", f"{tmp}/{unit.family}-test"], log)}
        out[unit.family] = r | {"load_before": load}
    return out


def calibration_loads(robot):
    """The 1-minute load averages before each of a robot's calibrations: its kinds of unit,
    then each baseline and Meta-DT family measured later (older files: one load for them all)."""
    loads = [robot["load_before"]]
    for entry in [*robot.get("baselines", {}).values(), *robot.get("meta_dt", {}).values()]:
        loads.append(entry.get("load_before", robot.get("baselines_load_before")))
    return [float(l.split()[0]) for l in loads if l]


def load_warning(ctx):
    """A line on how loaded the machine was while it calibrated (rates scale with it)."""
    robots = load(ctx)
    loads = {r: max(calibration_loads(v)) for r, v in robots.items()}
    busy = {r: l for r, l in loads.items() if l > os.cpu_count()}
    if not busy:
        return "calibration measured on an unloaded machine" if loads else "no calibration"
    return (f"calibration measured under load ({', '.join(f'{r} {l:g}' for r, l in busy.items())}"
            f" on {os.cpu_count()} cores): those minutes are pessimistic; on a quiet machine run "
            "`scripts/reproduce calibrate --force` (`--redo KIND`: one baseline again)")


def calibrated_kind(unit):
    """The key of `unit`'s own rates in a robot's calibration: a baseline's method, a Meta-DT
    data unit's family; None for the kinds the robot's entry covers as a whole."""
    if unit.kind == "baseline":
        return unit.method
    return unit.family if unit.kind == "meta-dt-data" else None


def check_kinds(kinds, units):
    """Refuses a kind to calibrate again that none of `units` is."""
    known = sorted({calibrated_kind(u) for u in units} - {None})
    unknown = [k for k in kinds if k not in known]
    if unknown:
        raise ReproError(f"--redo {','.join(unknown)}: not a calibrated kind of unit (the "
                         f"grid's: {', '.join(known)})")


def forget(cached, kinds, units):
    """Drops the rates of `kinds` from every robot of `cached`, so that they are measured
    again."""
    check_kinds(kinds, units)
    for robot in cached.values():
        for k in kinds:
            robot.get("baselines", {}).pop(k, None)
            robot.get("meta_dt", {}).pop(k, None)


def redo_only(cached, robots_needed, units, kinds):
    """`robots_needed` and `units` cut to the calibrated robots' units of `kinds`, whose rates
    are dropped from `cached`: a redo measures nothing else that is missing."""
    forget(cached, kinds, units)
    units = [u for u in units if calibrated_kind(u) in kinds]
    return [e for e in robots_needed if e.robot in cached], units


def calibrate(ctx, robots_needed, force=False, units=(), redo=()):
    """Measures the robots not cached yet (all of `robots_needed` with force), and the
    baselines of `units` on robots whose calibration lacks them; with `redo`, only those
    kinds, again; returns all."""
    cached = {} if force else load(ctx)
    if redo:
        robots_needed, units = redo_only(cached, robots_needed, units, redo)
    todo = [e for e in robots_needed if e.robot not in cached]
    baseline_todo = [e for e in robots_needed if e not in todo and (
        missing_baselines(cached, e, units) or missing_meta_dt(cached, e, units))]
    for exp in baseline_todo:
        missing = missing_baselines(cached, exp, units)
        data = missing_meta_dt(cached, exp, units)
        print(f"calibrating {', '.join([u.method for u in missing] + [u.id for u in data])} on "
              f"{exp.robot} (a few iterations or updates each)...", flush=True)
        tmp = tempfile.mkdtemp(prefix=f"apb-calibrate-{exp.robot}-")
        try:
            cached[exp.robot].setdefault("baselines", {}).update(
                calibrate_baselines(ctx, missing, tmp))
            cached[exp.robot].setdefault("meta_dt", {}).update(calibrate_meta_dt(ctx, data, tmp))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    for exp in todo:
        print(f"calibrating {exp.robot} ({exp.name} preset, a few seconds per kind of unit)...",
              flush=True)
        tmp = tempfile.mkdtemp(prefix=f"apb-calibrate-{exp.robot}-")
        try:
            load_before, start = load_average(), time.monotonic()
            cached[exp.robot] = calibrate_robot(ctx, exp, tmp)
            cached[exp.robot]["baselines"] = calibrate_baselines(
                ctx, missing_baselines({}, exp, units), tmp)
            cached[exp.robot]["meta_dt"] = calibrate_meta_dt(ctx, missing_meta_dt({}, exp, units),
                                                             tmp)
            cached[exp.robot].update(load_before=load_before, load_after=load_average(),
                                     seconds=round(time.monotonic() - start, 1),
                                     commit=ctx.binary.commit, measured=runner.utc_now())
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    if todo or baseline_todo:
        p = path(ctx)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        doc = {"cpu_model": cpu_model(), "kernel": gemm_kernel(ctx.binary), "cores": os.cpu_count(),
               "robots": cached}
        with open(p + ".tmp", "w") as f:
            json.dump(doc, f, indent=1, sort_keys=True)
        os.replace(p + ".tmp", p)
    return cached


def _training_seconds(r, learners, steps, updates, eval_every, episodes):
    evals = steps // eval_every + 1
    return (learners * updates / r["updates_per_s"] + learners * steps / r["sim_steps_per_s"]
            + evals * episodes * learners * EPISODE_STEPS / r["eval_steps_per_s"])


def meta_dt_seconds(unit, r, settings, stages=None):
    """Seconds of a Meta-DT unit from its family's rates, less the fraction of each stage
    already done (`stages`): stage 0 for the data unit (its SAC stage, "sac", then the
    datasets' roll-out); stages 1 and 2 and the test for the others."""
    sac_steps, tasks, per_task, wm_updates, dt_updates = commands.meta_dt_budget(unit)
    if unit.kind == "meta-dt-data":
        c = commands._preset(unit)["collect"]
        sac = _training_seconds(r["sac"], tasks, sac_steps,
                                sac_steps - int(c.get("start_steps", 2000)),
                                int(c.get("checkpoint_every", 4000)),
                                int(c.get("eval_episodes", 5)))
        return (sac * (1 - (stages or {}).get("sac", 0))
                + tasks * per_task / r["data_transitions_per_s"])
    sec = settings.meta_dt_episodes * r["test"]["s_per_episode"]
    for stage, updates in (("world-model", wm_updates), ("train", dt_updates)):
        s = r[stage]
        sec += (s["s_fixed"] + updates * s["s_per_update"]) * (1 - (stages or {}).get(stage, 0))
    return sec


def minutes(unit, rates, settings, stages=None):
    """Estimated minutes of the whole unit on this machine (of a meta-dt unit: what is left of
    its `stages`); None without a calibration."""
    r = rates.get(unit.experiment.robot)
    if r is None or unit.kind == "slot":
        return None
    exp = unit.experiment
    if unit.kind in ("meta-dt-data", "meta-dt"):
        m = r.get("meta_dt", {}).get(unit.family)
        if m is None:
            return None
        sec = meta_dt_seconds(unit, m, settings, stages)
    elif unit.kind == "baseline":
        b = r.get("baselines", {}).get(unit.method)
        if b is None:  # calibrated on another experiment of the robot, without this baseline
            return None
        iterations = 0 if unit.meta_trained_by else commands.baseline_iterations(unit)
        sec = b["s_fixed"] + iterations * b["s_per_iteration"]  # s_fixed holds apb maml's test
    elif unit.kind == "meta":
        m = exp.meta
        steps, start = int(m["steps"]), int(m.get("start_steps", 0))
        sec = _training_seconds(r["meta"], 1, steps, steps - start,
                                int(m["eval_every"]), int(m["eval_episodes"]))
    elif unit.kind == "adapt":
        a = exp.adapt
        kind = "adapt_scratch" if unit.method == "scratch" else "adapt_frozen"
        sec = _training_seconds(r[kind], settings.group_size, int(a["steps"]),
                                commands.adapt_updates(exp), int(a["eval_every"]),
                                int(a["eval_episodes"]))
    elif unit.kind == "expert":
        e = list(settings.expert)
        steps, start = int(commands.flag_value(e, "--steps")), int(
            commands.flag_value(e, "--start-steps"))
        sec = _training_seconds(r["expert"], 1, steps, steps - start,
                                int(commands.flag_value(e, "--eval-every")),
                                int(commands.flag_value(e, "--eval-episodes")))
    else:
        updates = int(commands.flag_value(list(settings.bc_extra), "--updates", 20000))
        b = r[f"bc_{unit.method}"]
        sec = (settings.bc_transitions / r["collect"]["transitions_per_s"]
               + settings.bc_seeds * (updates * b["s_per_update"] + b["s_fixed"]))
    return math.ceil(sec / 60 * 10) / 10
