"""Runs one unit with the frozen apb binary in its work dir (WORK/<unit id>), resuming a
checkpointed run, redoing one that cannot resume, and writes the finished unit into results/
(and its backbone or expert into data/backbones/) only when the run completed."""
import datetime
import json
import os
import re
import shlex
import shutil
import subprocess
import time

import h5py

from . import backbones, commands, lowered, store
from .machine import ROOT, ReproError, cpu_model, gemm_kernel, load_average, sha256

FINISHED = "finished.json"  # written into the work dir once its apb run(s) exited cleanly
BASELINE_FILES = ("ood_curve.csv", "meta_train.csv", "adaptation.csv",  # besides curve.csv
                  "eval_episodes.csv")
KEPT_POLICY = "policy.h5"  # apb maml's meta-trained θ, apb pearl's actor and encoder (a few
                           # hundred KB), which other experiments' units test
TEST_OUTPUT = {"maml": "ood_curve.csv", "pearl": "adaptation.csv"}  # of apb <command> --policy


class Context:
    def __init__(self, experiments, settings, results, work, backbones_dir, binary=None,
                 nice=10, lock_fd=None):
        self.experiments, self.settings = experiments, settings
        self.results, self.work, self.backbones_dir = results, work, backbones_dir
        self.binary, self.nice, self.lock_fd = binary, nice, lock_fd

    def results_dir(self, unit):
        return os.path.join(self.results, unit.id)

    def work_dir(self, unit):
        return os.path.join(self.work, unit.id)


def utc_now():
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def shell_line(args):
    return " ".join(shlex.quote(a) for a in args)


def _interrupt(child, signum):
    """The unit stops: apb gets the signal too (the unit resumes from its last checkpoint)."""
    lowered.forward(child, signum)
    raise KeyboardInterrupt(f"signal {signum}")


def run_apb(ctx, args, log_path):
    """Runs `apb ARGS` at nice, logging to `log_path`; returns (exit code, wall seconds)."""
    env = dict(os.environ, APB_DATA=os.path.join(ROOT, "data"))
    start = time.monotonic()
    with open(log_path, "a") as log:
        log.write(f"# {utc_now()} {shell_line(['apb', *args])}\n")
        log.flush()
        fds = (ctx.lock_fd,) if ctx.lock_fd is not None else ()
        rc = lowered.run([ctx.binary.path, *args], ctx.nice, _interrupt, cwd=ROOT, env=env,
                         stdout=log, stderr=subprocess.STDOUT, pass_fds=fds)
    return rc, time.monotonic() - start


def last_line(log_path, prefix):
    found = ""
    with open(log_path, errors="replace") as f:
        for line in f:
            for piece in line.split("\r"):
                if piece.startswith(prefix):
                    found = piece.strip()
    return found


def read_text(path):
    with open(path) as f:
        return f.read()


def recorded_args(work):
    path = os.path.join(work, "command.txt")
    return read_text(path).splitlines() if os.path.exists(path) else None


def load_attempts(work):
    path = os.path.join(work, "attempts.json")
    return json.loads(read_text(path)) if os.path.exists(path) else []


def save_attempts(work, attempts):
    with open(os.path.join(work, "attempts.json.tmp"), "w") as f:
        json.dump(attempts, f, indent=1)
    os.replace(os.path.join(work, "attempts.json.tmp"), os.path.join(work, "attempts.json"))


def clear(work):
    """Empties a work dir but for its record of attempts (the unit's wall time and kills)."""
    keep = load_attempts(work)
    shutil.rmtree(work)
    os.makedirs(work)
    save_attempts(work, keep)


def attempt(ctx, work, args, log):
    """One apb process of a unit, recorded in WORK/attempts.json (a killed one keeps
    'wall_s': null)."""
    attempts = load_attempts(work)
    attempts.append({"command": shell_line(["apb", *args]), "started": utc_now(),
                     "commit": ctx.binary.commit, "load": load_average(), "wall_s": None,
                     "exit": None})
    save_attempts(work, attempts)
    rc, wall = run_apb(ctx, args, log)
    attempts[-1].update(wall_s=round(wall, 1), exit=rc)
    save_attempts(work, attempts)
    return rc


def resolved(args):
    """`args` as apb records them in DIR/command.txt (tool/invocation.cc's Resolved): an
    argument naming an existing path (a '/' in it, or .h5/.hdf5/.toml) made absolute from the
    repository root, apb's working directory."""
    out = []
    for a in args:
        path = os.path.join(ROOT, a)
        looks = not a.startswith("--") and ("/" in a or a.endswith((".h5", ".hdf5", ".toml")))
        out.append(os.path.normpath(path) if looks and os.path.exists(path) else a)
    return out


def without_out(args):
    """`args` less `--out DIR` (a resumed run records its command without it: invocation.cc)."""
    i = args.index("--out") if "--out" in args else len(args)
    return args[:i] + args[i + 2:]


def same_run(work, args, identity):
    """Whether `work` holds apb's run of `args` (in `work`) made by the same binary and
    inputs, first started or resumed."""
    marker = os.path.join(work, "binary.sha256")
    recorded = recorded_args(work)
    return (os.path.exists(marker) and read_text(marker).strip() == identity and
            recorded is not None and without_out(recorded) == without_out(resolved(args)))


def run_resumable(ctx, label, work, args, resume_file, log, inputs=()):
    """One apb run of `args` in `work`, continued with `apb <command> --resume` when `work`
    holds the same run (command, binary, `inputs`) with `resume_file` in it, else started
    afresh (a unit is the work of one binary); returns apb's exit code."""
    identity = " ".join([ctx.binary.sha256, *inputs])
    resumable = same_run(work, args, identity) and os.path.exists(os.path.join(work, resume_file))
    if os.path.isdir(work) and not resumable:
        print(f"   {label}: work dir {work} cannot be resumed (no {resume_file}, another "
              "command, binary or input): starting it again", flush=True)
        clear(work)
    os.makedirs(work, exist_ok=True)
    with open(os.path.join(work, "binary.sha256"), "w") as f:
        f.write(identity + "\n")
    rc = None
    if resumable:
        print(f"   {label}: resuming from {work}/{resume_file}", flush=True)
        rc = attempt(ctx, work, [args[0], "--resume", commands.rel(work)], log)
        if rc != 0:
            print(f"   {label}: resume failed (exit {rc}, {log}): starting again", flush=True)
            clear(work)
    if rc != 0:
        rc = attempt(ctx, work, args, log)
    return rc


def train(ctx, unit):
    """The unit's one training run, resumed from its checkpoint when its command matches."""
    work = ctx.work_dir(unit)
    log = work + ".log"
    if os.path.exists(os.path.join(work, FINISHED)):
        return
    args = commands.training_command(unit, ctx.settings, work)
    steps = commands.planned_steps(unit, ctx.settings)
    rc = run_resumable(ctx, unit.id, work, args, "checkpoint.h5", log)
    final = last_line(log, "final evaluation at step")
    at = "final evaluation at step" + (f" {steps}:" if steps is not None else " ")
    if rc != 0 or not final.startswith(at):
        raise ReproError(f"unit {unit.id}: apb exited {rc} without its final evaluation"
                         f"{f' at step {steps}' if steps is not None else ''}; see {log}")
    with open(os.path.join(work, FINISHED), "w") as f:
        json.dump({"final_evaluation": final, "timing": last_line(log, "time:")}, f)


def machine_record(ctx, work, attempts=None):
    attempts = load_attempts(work) if attempts is None else attempts
    walls = [a["wall_s"] for a in attempts if a["wall_s"] is not None]
    return {"commit": ctx.binary.commit, "binary_sha256": ctx.binary.sha256,
            "cpu_model": cpu_model(), "kernel": gemm_kernel(ctx.binary), "cores": os.cpu_count(),
            "nice": ctx.nice, "wall_s": round(sum(walls), 1),
            "killed_attempts": sum(a["wall_s"] is None for a in attempts),
            "attempts": attempts, "finished": utc_now()}


def unit_record(ctx, unit, work, attempts=None, **extra):
    exp = unit.experiment
    record = {"unit": unit.id, "kind": unit.kind, "experiment": exp.name,
              "preset": commands.preset_arg(exp), "method": unit.method,
              "protocol": unit.protocol, "seed": unit.seed}
    record.update(machine_record(ctx, work, attempts))
    record.update(extra)
    return json.dumps(record, indent=1, sort_keys=True) + "\n"


def file_record(path):
    return {"file": commands.rel(path), "sha256": sha256(path)}


def finish_training(ctx, unit):
    work = ctx.work_dir(unit)
    done = json.loads(read_text(os.path.join(work, FINISHED)))
    curve = read_text(os.path.join(work, "curve.csv"))
    config = read_text(os.path.join(work, "config.toml"))
    args = recorded_args(work)
    extra = {"learners": len(backbones.curve_arrays(curve)[1][0]),
             "steps": commands.planned_steps(unit, ctx.settings), **done}
    if unit.kind == "adapt" and unit.method == "apb":
        extra["backbone"] = file_record(unit.backbone)
    if unit.kind in ("meta", "expert"):
        target = unit.backbone if unit.kind == "meta" else unit.expert_file
        source = os.path.join(work, "backbone.h5" if unit.kind == "meta" else "policy.h5")
        steps, returns = backbones.curve_arrays(curve)
        provenance = {"unit": unit.id, "preset": unit.experiment.name,
                      "command": shell_line(["apb", *args]), "commit": ctx.binary.commit,
                      "steps": extra["steps"], "config": config, "curve_steps": steps,
                      "curve_returns": returns, "cpu": cpu_model(),
                      "kernel": gemm_kernel(ctx.binary),
                      "final_evaluation": done["final_evaluation"]}
        if unit.kind == "meta":
            provenance.update(tasks=ctx.settings.meta_tasks, seed=ctx.settings.meta_seed,
                              meta_train=backbones.section_text(unit.experiment.preset_path,
                                                                "meta_train"))
        backbones.write(source, target, provenance)
        extra["backbone" if unit.kind == "meta" else "expert"] = file_record(target)
    if unit.kind == "baseline":
        extra.update(preset_file=file_record(unit.preset_file),
                     iterations=commands.baseline_iterations(unit))
    files = {"curve.csv": curve, "config.toml": config,
             "command.txt": shell_line(["apb", *args]) + "\n",
             store.UNIT_JSON: unit_record(ctx, unit, work, **extra)}
    for name in BASELINE_FILES:  # the test on the OOD task(s): apb maml's, pearl's, varibad's
        if unit.kind == "baseline" and os.path.exists(os.path.join(work, name)):
            files[name] = read_text(os.path.join(work, name))
    if unit.kind == "baseline" and commands.BASELINES[unit.method][1] in TEST_OUTPUT:
        with open(os.path.join(work, KEPT_POLICY), "rb") as f:
            files[KEPT_POLICY] = f.read()
    store.write_unit(ctx.results_dir(unit), files)


def donor_policy(ctx, unit):
    """The policy file of the unit whose meta-training `unit` shares, if it is kept in
    results/ (units finished before results kept it have none: then `unit` meta-trains)."""
    if not unit.meta_trained_by:
        return None
    path = os.path.join(ctx.results, unit.meta_trained_by, KEPT_POLICY)
    return path if os.path.exists(path) else None


def run_test_only(ctx, unit, policy):
    """The OOD test of another unit's meta-trained policy (a few minutes, no checkpoint:
    a killed attempt starts again)."""
    work = ctx.work_dir(unit)
    log = work + ".log"
    if os.path.isdir(work):
        clear(work)
    os.makedirs(work, exist_ok=True)
    args = commands.baseline_test_only(unit, work, policy)
    output = TEST_OUTPUT[commands.BASELINES[unit.method][1]]
    if attempt(ctx, work, args, log) != 0 or not os.path.exists(os.path.join(work, output)):
        raise ReproError(f"unit {unit.id}: apb {args[0]} --policy failed; see {log}")
    extra = {"meta_trained_by": unit.meta_trained_by, "policy": file_record(policy),
             "preset_file": file_record(unit.preset_file),
             "iterations": commands.baseline_iterations(unit)}
    files = {"config.toml": read_text(os.path.join(work, "config.toml")),
             "command.txt": shell_line(["apb", *recorded_args(work)]) + "\n",
             output: read_text(os.path.join(work, output)),
             store.UNIT_JSON: unit_record(ctx, unit, work, **extra)}
    store.write_unit(ctx.results_dir(unit), files)


def bc_progress(settings):
    def progress(work):
        seeds = range(1, settings.bc_seeds + 1)
        done = sum(os.path.exists(os.path.join(work, f"seed{s}", "bc.h5")) for s in seeds)
        return done / len(seeds)
    return progress


def run_bc(ctx, unit):
    """Demonstrations from the committed expert, then one `apb bc` per seed; a seed whose
    bc.h5 exists is kept (bc.h5 is written atomically at the end of its run)."""
    work = ctx.work_dir(unit)
    log = work + ".log"
    os.makedirs(work, exist_ok=True)
    # what this unit's seeds depend on: another binary, expert or backbone starts it again
    inputs = " ".join([ctx.binary.sha256, sha256(unit.expert_file)] +
                      ([sha256(unit.backbone)] if unit.method == "apb" else []))
    marker = os.path.join(work, "inputs.sha256")
    if not (os.path.exists(marker) and read_text(marker).strip() == inputs and
            os.path.exists(os.path.join(work, "demos.h5"))):
        clear(work)
        if attempt(ctx, work, commands.collect(unit, ctx.settings, work), log) != 0:
            raise ReproError(f"unit {unit.id}: apb collect failed; see {log}")
        with open(marker, "w") as f:
            f.write(inputs + "\n")
    lines = [shell_line(["apb", *commands.collect(unit, ctx.settings, work)])]
    returns, losses = ["seed,episode,return\n"], ["seed,step,loss\n"]
    settings = {}
    for seed in range(1, ctx.settings.bc_seeds + 1):
        args = commands.bc(unit, ctx.settings, work, seed)
        lines.append(shell_line(["apb", *args]))
        out = os.path.join(work, f"seed{seed}")
        if not os.path.exists(os.path.join(out, "bc.h5")):
            shutil.rmtree(out, ignore_errors=True)
            if attempt(ctx, work, args, log) != 0:
                raise ReproError(f"unit {unit.id}: apb bc seed {seed} failed; see {log}")
        with h5py.File(os.path.join(out, "bc.h5"), "r") as f:
            returns += [f"{seed},{i},{r!r}\n" for i, r in enumerate(f["eval_returns"][:])]
            losses += [f"{seed},{s},{l!r}\n" for s, l in zip(f["loss_steps"][:], f["losses"][:])]
            settings = {k: (v.decode() if isinstance(v, bytes) else
                            v.item() if hasattr(v, "item") else v)
                        for k, v in f.attrs.items() if k not in ("seed", "demos", "backbone")}
    extra = {"bc": settings, "seeds": ctx.settings.bc_seeds,
             "expert": file_record(unit.expert_file)}
    if unit.method == "apb":
        extra["backbone"] = file_record(unit.backbone)
    files = {"returns.csv": "".join(returns), "loss.csv": "".join(losses),
             "command.txt": "\n".join(lines) + "\n",
             store.UNIT_JSON: unit_record(ctx, unit, work, **extra)}
    store.write_unit(ctx.results_dir(unit), files)


def run_unit(ctx, unit):
    from . import meta_dt  # it builds on this module
    if unit.kind == "bc":
        run_bc(ctx, unit)
    elif unit.kind == "meta-dt-data":
        meta_dt.run_data(ctx, unit)
    elif unit.kind == "meta-dt":
        meta_dt.run_experiment(ctx, unit)
    elif donor_policy(ctx, unit):
        run_test_only(ctx, unit, donor_policy(ctx, unit))
    else:
        train(ctx, unit)
        finish_training(ctx, unit)
    if unit.kind != "meta-dt-data":  # its work dir holds the datasets its experiments read
        shutil.rmtree(ctx.work_dir(unit), ignore_errors=True)  # checkpoints: large, regenerable
    log = ctx.work_dir(unit) + ".log"
    if os.path.exists(log):
        os.replace(log, log + ".finished")


def parse_timing(line):
    """{'wall': .., 'simulation': .., 'learning': .., 'evaluation': ..} from apb's time line."""
    m = re.match(r"time: ([\d.]+) s wall; simulation ([\d.]+) s, learning ([\d.]+) s .*"
                 r"evaluation ([\d.]+) s", line)
    if not m:
        raise ReproError(f"cannot read apb's timing line: {line!r}")
    return dict(zip(("wall", "simulation", "learning", "evaluation"), map(float, m.groups())))
