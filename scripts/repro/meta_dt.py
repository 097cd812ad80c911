"""Meta-DT's units (docs/meta_dt.md). `meta-dt-data/<family>`: stage 0, `apb meta-dt collect
--reduced`; its datasets stay in its work dir WORK/meta-dt-data/<family>/data (large, not
committed), results/ keeps medium.h5 (every task's medium checkpoint, a few MB), medium.csv,
the config, the command, the SAC stage's curve and every dataset's sha256. Where the datasets
are gone, the unit rolls them out again from its kept medium.h5 in a minute or two (`apb
meta-dt collect --medium`: no SAC stage), the datasets of its record bit for bit.
`<experiment>/meta-dt/seed<S>`: stages 1 and 2 (at the preset's reduced budget) of seed S on
those datasets, in WORK/meta-dt-data/<family>/seed<S>/{world-model,train}
(shared by the experiments of the family: the second one finds them done), each resumed from
its checkpoint; then the test on the experiment's OOD task in the unit's own work dir."""
import hashlib
import json
import os

import h5py
import numpy as np

from . import commands, runner, store
from .machine import ReproError, sha256

DATASETS = "data"
STAGES = ("world-model", "train")
MODEL = {"world-model": "world_model.h5", "train": "policy.h5"}
PREFIX = {"world-model": "wm", "train": "dt"}  # of its files in the unit's results folder
MEDIUM = "medium.h5"  # the data unit's medium checkpoints: kept in results/, the datasets not


def data_work(ctx, unit):
    """The work dir of the data unit of a meta-dt or meta-dt-data unit."""
    return os.path.join(ctx.work, "meta-dt-data", unit.family)


def data_results(ctx, unit):
    return os.path.join(ctx.results, "meta-dt-data", unit.family)


def stage_dir(ctx, unit, stage):
    return os.path.join(data_work(ctx, unit), f"seed{unit.seed}", stage)


def dataset_names(folder):
    d = os.path.join(folder, DATASETS)
    return sorted(f for f in os.listdir(d) if f.endswith(".h5")) if os.path.isdir(d) else []


def content_sha256(path, work):
    """sha256 of a dataset's arrays and attributes, its policy_source without the path of the
    work dir `work`: not of the file's bytes, which HDF5 stamps with the time each object was
    made (a dataset regenerated bit for bit, here or on another machine, is another file)."""
    h = hashlib.sha256()

    def add(name, obj):
        h.update(name.encode() + b"\0")
        for key in sorted(obj.attrs):
            value = obj.attrs[key]
            if key == "policy_source":
                text = value.decode() if isinstance(value, bytes) else str(value)
                value = text.replace(os.path.abspath(work), "")
            h.update(key.encode() + b"\0" + np.asarray(value).tobytes() + b"\0")
        if isinstance(obj, h5py.Dataset):
            h.update(f"{obj.dtype} {obj.shape}".encode() + np.ascontiguousarray(obj[()]).tobytes())

    with h5py.File(path, "r") as f:
        add("/", f)
        names = []
        f.visit(names.append)
        for name in sorted(names):
            add(name, f[name])
    return h.hexdigest()


def datasets_digest(files):
    """One sha256 over the datasets' names and sha256s ({name: {"sha256": ..}})."""
    text = "".join(f"{files[n]['sha256']}  {n}\n" for n in sorted(files))
    return hashlib.sha256(text.encode()).hexdigest()


def datasets_gone(ctx, unit, record):
    """None if the data unit's work dir holds the datasets its unit.json lists (names and
    sizes; the sha256 is checked when a unit reads them), else what is wrong."""
    want, folder = record.get("datasets", {}), data_work(ctx, unit)
    if not want:
        return f"{store.UNIT_JSON} lists no dataset"
    for name, f in sorted(want.items()):
        path = os.path.join(folder, DATASETS, name)
        if not os.path.exists(path):
            return f"{commands.rel(path)} is missing"
        if os.path.getsize(path) != f["bytes"]:
            return f"{commands.rel(path)} is not the dataset of its record (size)"
    extra = sorted(set(dataset_names(folder)) - set(want))
    if extra:
        return f"{commands.rel(folder)}/{DATASETS} holds datasets not in its record: {extra[0]}"
    return None


def kept_medium(ctx, unit):
    """The finished data unit's medium.h5 in results/, or None (none finished, or one that
    finished before results kept it: its datasets come from its SAC stage again)."""
    results = data_results(ctx, unit)
    path = os.path.join(results, MEDIUM)
    return path if store.verify(results) is None and os.path.exists(path) else None


def data_progress(work):
    """Fraction of stage 0 done: its SAC stage's (the datasets take minutes of hours)."""
    if os.path.exists(os.path.join(work, "sac", "finished.txt")):
        return 0.99
    return store.work_progress(os.path.join(work, "sac"))


def stage_progress(ctx, unit):
    """{stage: fraction done} of a meta-dt unit's stages 1 and 2 in the shared work dir."""
    out, budget = {}, commands.meta_dt_budget(unit)
    for stage, updates in zip(STAGES, budget[3:]):
        d = stage_dir(ctx, unit, stage)
        out[stage] = 1.0 if os.path.exists(os.path.join(d, runner.FINISHED)) else 0.0
        try:
            with open(os.path.join(d, "curve.csv")) as f:
                last = int(f.readlines()[-1].split(",")[0])
            out[stage] = max(out[stage], min(1.0, last / updates))
        except (OSError, IndexError, ValueError):
            pass
    return out


def run_data(ctx, unit):
    """Stage 0 in its work dir (continued with `apb meta-dt --resume`: the SAC stage from its
    checkpoint, then the datasets not written yet; a finished run only rewrites medium.csv),
    then its small files into results/, replacing a record whose datasets were gone and whose
    medium.h5 was not kept. With a kept medium.h5: roll_out_again."""
    medium = kept_medium(ctx, unit)
    if medium:
        return roll_out_again(ctx, unit, medium)
    work = ctx.work_dir(unit)
    log = work + ".log"
    args = commands.meta_dt_collect(unit, ctx.settings, work)
    rc = runner.run_resumable(ctx, unit.id, work, args, "identity.toml", log)
    wrote = runner.last_line(log, "wrote ")
    if rc != 0 or not wrote.endswith("medium.csv"):
        raise ReproError(f"unit {unit.id}: apb meta-dt collect exited {rc} without writing its "
                         f"datasets; see {log}")
    names = dataset_names(work)
    datasets = {n: {"sha256": content_sha256(os.path.join(work, DATASETS, n), work),
                    "bytes": os.path.getsize(os.path.join(work, DATASETS, n))} for n in names}
    sac_steps, tasks, per_task, _, _ = commands.meta_dt_budget(unit)
    if len(names) != tasks:
        raise ReproError(f"unit {unit.id}: {work}/{DATASETS} holds {len(names)} datasets, the "
                         f"preset {tasks} tasks")
    extra = {"preset_file": runner.file_record(unit.preset_file), "sac_steps": sac_steps,
             "tasks": tasks, "transitions_per_task": per_task, "datasets": datasets,
             "datasets_sha256": datasets_digest(datasets), "final": wrote,
             "timing": runner.last_line(log, "time:")}
    with open(os.path.join(work, MEDIUM), "rb") as f:
        medium = f.read()
    files = {MEDIUM: medium, "medium.csv": runner.read_text(os.path.join(work, "medium.csv")),
             "config.toml": runner.read_text(os.path.join(work, "config.toml")),
             "curve.csv": runner.read_text(os.path.join(work, "sac", "curve.csv")),
             "command.txt": runner.shell_line(["apb", *args]) + "\n",
             store.UNIT_JSON: runner.unit_record(ctx, unit, work, **extra)}
    store.write_unit(ctx.results_dir(unit), files, replace=True)


def roll_out_again(ctx, unit, medium):
    """The datasets of a finished data unit, gone from its work dir, rolled out again from its
    kept medium.h5 (no SAC stage); its record stays, as they must be its datasets bit for bit."""
    work = ctx.work_dir(unit)
    log = work + ".log"
    if os.path.isdir(work):
        runner.clear(work)
    os.makedirs(work, exist_ok=True)
    args = commands.meta_dt_collect(unit, ctx.settings, work) + ["--medium", medium]
    if runner.attempt(ctx, work, args, log) != 0 or \
            not runner.last_line(log, "wrote ").endswith("medium.csv"):
        raise ReproError(f"unit {unit.id}: apb meta-dt collect --medium did not write its "
                         f"datasets; see {log}")
    why = mismatch(ctx, unit, store.read_unit_json(data_results(ctx, unit)))
    if why:
        raise ReproError(f"unit {unit.id}: the datasets rolled out again from "
                         f"{commands.rel(medium)} are not those of its record: {why} (remove "
                         f"{commands.rel(data_results(ctx, unit))} to redo the unit)")
    print(f"   {unit.id}: its datasets rolled out again from {commands.rel(medium)}, those of "
          "its record", flush=True)


def mismatch(ctx, unit, record):
    """None if the work dir holds the datasets of the data unit's record, sha256 included,
    else what differs."""
    why = datasets_gone(ctx, unit, record)
    if why is None:
        folder = os.path.join(data_work(ctx, unit), DATASETS)
        for name, f in sorted(record["datasets"].items()):
            if content_sha256(os.path.join(folder, name), data_work(ctx, unit)) != f["sha256"]:
                return f"{commands.rel(os.path.join(folder, name))} does not match its sha256"
    return why


def checked_datasets(ctx, unit):
    """The data unit's record, once its datasets' sha256 match it."""
    results = data_results(ctx, unit)
    if store.verify(results) is not None:
        raise ReproError(f"unit {unit.id}: {results} is not a finished unit")
    record = store.read_unit_json(results)
    why = mismatch(ctx, unit, record)
    if why:
        raise ReproError(f"unit {unit.id}: the datasets of {unit.deps[0]}: {why} (redo it: "
                         f"scripts/reproduce run --only {unit.deps[0]})")
    return record


def run_stage(ctx, unit, stage, args, inputs):
    """Stage 1 or 2 of the unit's seed: kept when done with the same command, binary and
    inputs (False: not run here), else resumed from its checkpoint or started again."""
    d = stage_dir(ctx, unit, stage)
    if os.path.exists(os.path.join(d, runner.FINISHED)) and \
            runner.same_run(d, args, " ".join([ctx.binary.sha256, *inputs])):
        print(f"   {unit.id}: {stage} done in {d}", flush=True)
        return False
    log = d + ".log"
    rc = runner.run_resumable(ctx, f"{unit.id}: {stage}", d, args, "checkpoint.h5", log, inputs)
    final = runner.last_line(log, "final loss at step")
    updates = commands.meta_dt_budget(unit)[3 if stage == "world-model" else 4]
    if rc != 0 or not final.startswith(f"final loss at step {updates}:"):
        raise ReproError(f"unit {unit.id}: apb meta-dt {stage} exited {rc} without its final "
                         f"loss at update {updates}; see {log}")
    with open(os.path.join(d, runner.FINISHED), "w") as f:
        json.dump({"final": final, "timing": runner.last_line(log, "time:")}, f)
    return True


def run_experiment(ctx, unit):
    """Stages 1 and 2 of the unit's seed (shared by its family's experiments), then the test
    on the experiment's OOD task, then its results."""
    record = checked_datasets(ctx, unit)
    digest = record["datasets_sha256"]
    data = os.path.join(data_work(ctx, unit), DATASETS)
    models = {s: os.path.join(stage_dir(ctx, unit, s), MODEL[s]) for s in STAGES}
    lines, files, done, reused = [], {}, {}, []
    for stage in STAGES:
        inputs = [digest] + ([sha256(models["world-model"])] if stage == "train" else [])
        args = commands.meta_dt_stage(unit, ctx.settings, stage, data, models["world-model"],
                                      stage_dir(ctx, unit, stage))
        if not run_stage(ctx, unit, stage, args, inputs):
            reused.append(stage)
        d = stage_dir(ctx, unit, stage)
        lines.append(runner.shell_line(["apb", *args]))
        files[f"{PREFIX[stage]}_curve.csv"] = runner.read_text(os.path.join(d, "curve.csv"))
        files[f"{PREFIX[stage]}_config.toml"] = runner.read_text(os.path.join(d, "config.toml"))
        done[stage] = json.loads(runner.read_text(os.path.join(d, runner.FINISHED)))
    work = ctx.work_dir(unit)
    if os.path.isdir(work):
        runner.clear(work)
    os.makedirs(work, exist_ok=True)
    args = commands.meta_dt_test(unit, ctx.settings, models["world-model"], models["train"],
                                 os.path.join(work, "test"))
    lines.append(runner.shell_line(["apb", *args]))
    log = work + ".log"
    if runner.attempt(ctx, work, args, log) != 0:
        raise ReproError(f"unit {unit.id}: apb meta-dt test failed; see {log}")
    files["ood_curve.csv"] = runner.read_text(os.path.join(work, "test", "ood_curve.csv"))
    _, tasks, per_task, wm_updates, dt_updates = commands.meta_dt_budget(unit)
    # the unit's wall time is that of the stages it ran (a reused one is its first unit's)
    attempts = [a for s in STAGES if s not in reused
                for a in runner.load_attempts(stage_dir(ctx, unit, s))]
    extra = {"preset_file": runner.file_record(unit.preset_file), "datasets_sha256": digest,
             "data_unit": unit.deps[0], "sac_steps": record["sac_steps"],
             "world_model": runner.file_record(models["world-model"]),
             "policy": runner.file_record(models["train"]), "stages": done,
             "reused_stages": reused,  # done earlier, by this family's other experiment
             "test": {"episodes": ctx.settings.meta_dt_episodes,
                      "horizon": commands.EPISODE_STEPS,
                      "line": runner.last_line(log, "meta-dt test")},
             "budget": f"{wm_updates:,} world-model and {dt_updates:,} transformer updates on "
                       f"{tasks} datasets of {per_task:,} transitions (SAC at "
                       f"{record['sac_steps']:,} steps per task)"}
    files["command.txt"] = "\n".join(lines) + "\n"
    files[store.UNIT_JSON] = runner.unit_record(
        ctx, unit, work, attempts=attempts + runner.load_attempts(work), **extra)
    store.write_unit(ctx.results_dir(unit), files)


def stale_reason(ctx, unit, record, changed):
    """Why a finished meta-dt(-data) unit no longer fits (its preset or datasets changed)."""
    reason = changed(record, "preset_file", unit.preset_file)
    if reason or unit.kind == "meta-dt-data":
        return reason
    results = data_results(ctx, unit)
    if store.verify(results) is not None:
        return f"its data unit {unit.deps[0]} is not finished (redo it, or remove this unit)"
    if store.read_unit_json(results).get("datasets_sha256") != record.get("datasets_sha256"):
        return (f"made with other datasets than {unit.deps[0]}'s (remove the unit to redo it)")
    return None
