"""A finished `apb meta-train` run made outside scripts/reproduce (e.g. the lead's run in
runs/cv-meta100k) imported as the grid's meta-training unit: its backbone into
data/backbones/ with provenance, its curve, config and command into results/. Only a run
whose command is exactly the unit's (the preset, the grid's tasks and seed, no overrides)
and that reached its final evaluation is accepted."""
import json
import os

from . import backbones, commands, runner, store
from .machine import ReproError, cpu_model, gemm_kernel, kernel_of, sha256


def _check_command(args, unit, settings, run_dir):
    exp = unit.experiment
    problems = []
    if not args or args[0] != "meta-train":
        problems.append("it is not an 'apb meta-train' run")
    value = lambda flag: commands.flag_value(args, flag)  # noqa: E731
    preset = value("--preset") or ""
    name = os.path.splitext(os.path.basename(preset))[0]
    if name not in (exp.name, unit.id.split("/")[1]):
        problems.append(f"--preset {preset!r}, not {exp.name!r}")
    for flag, want in (("--tasks", settings.meta_tasks), ("--seed", settings.meta_seed),
                       ("--steps", exp.meta["steps"])):
        if value(flag) is not None and int(value(flag)) != int(want):
            problems.append(f"{flag} {value(flag)}, the grid's is {want}")
        if value(flag) is None and flag == "--seed":
            problems.append(f"no --seed (the grid's is {want})")
    for flag in ("--set", "--family", "--start-steps", "--eval-every", "--eval-episodes",
                 "--batch"):
        if flag in args:
            problems.append(f"it overrides the preset with {flag}")
    if problems:
        raise ReproError(f"{run_dir}/command.txt ({' '.join(args)}) is not the unit "
                         f"{unit.id}: " + "; ".join(problems))


def import_meta_run(ctx, units, run_dir, experiment, commit, log, binary=None):
    exp_units = [u for u in units if u.kind == "meta" and (
        u.experiment.name == experiment or
        any(d == u.id for v in units if v.experiment.name == experiment for d in v.deps))]
    if not exp_units:
        raise ReproError(f"--experiment {experiment}: no meta-training unit of that name")
    unit = exp_units[0]
    for name in ("backbone.h5", "curve.csv", "config.toml", "command.txt"):
        if not os.path.exists(os.path.join(run_dir, name)):
            raise ReproError(f"{run_dir}: no {name} (not a finished apb meta-train run)")
    args = runner.recorded_args(run_dir)
    _check_command(args, unit, ctx.settings, run_dir)
    steps = int(unit.experiment.meta["steps"])
    final = runner.last_line(log, "final evaluation at step")
    if not final.startswith(f"final evaluation at step {steps}:"):
        raise ReproError(f"{log}: no 'final evaluation at step {steps}' line: the run has not "
                         "finished")
    curve = runner.read_text(os.path.join(run_dir, "curve.csv"))
    curve_steps, returns = backbones.curve_arrays(curve)
    if curve_steps[-1] != steps or returns.shape[1] != ctx.settings.meta_tasks:
        raise ReproError(f"{run_dir}/curve.csv ends at step {curve_steps[-1]} with "
                         f"{returns.shape[1]} tasks; the unit needs {steps} and "
                         f"{ctx.settings.meta_tasks}")
    if os.path.isdir(ctx.results_dir(unit)) and store.verify(ctx.results_dir(unit)) is None:
        raise ReproError(f"{ctx.results_dir(unit)} is already a finished unit")
    timing = runner.last_line(log, "time:")
    kernel = kernel_of(binary) if binary else gemm_kernel()
    config = runner.read_text(os.path.join(run_dir, "config.toml"))
    command = runner.shell_line(["apb", *args])
    backbones.write(os.path.join(run_dir, "backbone.h5"), unit.backbone, {
        "unit": unit.id, "preset": unit.experiment.name, "command": command, "commit": commit,
        "steps": steps, "tasks": ctx.settings.meta_tasks, "seed": ctx.settings.meta_seed,
        "meta_train": backbones.section_text(unit.experiment.preset_path, "meta_train"),
        "config": config, "curve_steps": curve_steps, "curve_returns": returns,
        "cpu": cpu_model(), "kernel": kernel, "final_evaluation": final,
        "imported_from": os.path.abspath(run_dir)})
    record = {"unit": unit.id, "kind": "meta", "experiment": unit.experiment.name,
              "preset": commands.preset_arg(unit.experiment), "commit": commit,
              "binary_sha256": sha256(binary) if binary else None, "cpu_model": cpu_model(),
              "kernel": kernel, "cores": os.cpu_count(),
              "wall_s": runner.parse_timing(timing)["wall"], "final_evaluation": final,
              "timing": timing, "steps": steps, "learners": ctx.settings.meta_tasks,
              "imported_from": os.path.abspath(run_dir), "finished": runner.utc_now(),
              "backbone": runner.file_record(unit.backbone)}
    store.write_unit(ctx.results_dir(unit), {
        "curve.csv": curve, "config.toml": config, "command.txt": command + "\n",
        store.UNIT_JSON: json.dumps(record, indent=1, sort_keys=True) + "\n"})
    return unit
