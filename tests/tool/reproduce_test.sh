#!/usr/bin/env bash
# scripts/reproduce end to end on the test grid (data/presets/test-*.toml, seconds per unit):
# a unit killed with SIGKILL mid-run is reported partial, never done, and the next run resumes
# it from its checkpoint to the same curve as a run never stopped; a unit folder without a
# valid manifest is partial and redone; the provenance attributes of a backbone do not change
# what `apb adapt --backbone` does; a backbone whose provenance does not match the preset is
# refused by name; a Meta-DT unit killed in its second stage continues there, and a Meta-DT
# data unit whose datasets are gone says so and blocks the units that read them until it is
# redone; the whole grid finishes (the baselines' units with it: MAML, ANIL, CAVIA, PEARL,
# VariBAD and Meta-DT on tiny presets), scripts/pearl_in_distribution tests the PEARL unit on its
# training range, and scripts/figures redraws the same document twice.
#   reproduce_test.sh PATH_TO_APB
set -euo pipefail
apb="$(realpath "$1")"
root="$(cd "$(dirname "$0")/../.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
export APB_BIN="$apb" APB_COMMIT=test APB_NICE=0 APB_DATA="$root/data"
repro=("$root/scripts/reproduce" --grid test --results "$work/results"
       --backbones "$work/backbones" --work "$work/runs")
state_of() {  # state_of UNIT: its state column in `status --units`
  "${repro[@]}" status --units | awk -v u="$1" '$1 == u { print $2 }'
}

# 0. the grid names the CPU as apb does (unit records, calibration keys)
grid_cpu=$(PYTHONPATH="$root/scripts" /usr/bin/python3 -c \
  'from repro.machine import cpu_model; print(cpu_model())')
apb_cpu=$("$apb" --version | sed -n 's/^cpu: //p')
[[ "$grid_cpu" == "$apb_cpu" ]] || fail "the grid names the CPU '$grid_cpu', apb '$apb_cpu'"
# ... and the kernel as the binary that runs the units reports it, not as the CPU flags suggest
printf '#!/bin/sh\necho "apb 0.1.0"\necho "gemm: eigen"\n' > "$work/eigen-apb"
chmod +x "$work/eigen-apb"
kernels=$(PYTHONPATH="$root/scripts" /usr/bin/python3 -c '
import sys
from repro.machine import Binary, kernel_of, machine_key
print(kernel_of(sys.argv[1]), machine_key(Binary(sys.argv[1], "test")).split("-")[-2])' \
  "$work/eigen-apb")
[[ "$kernels" == "eigen eigen" ]] || fail "the grid took the kernel of a 'gemm: eigen' build as '$kernels'"
apb_kernel=$("$apb" --version | sed -n 's/^gemm: \([a-z0-9]*\).*/\1/p')
grid_kernel=$(PYTHONPATH="$root/scripts" /usr/bin/python3 -c \
  'import sys; from repro.machine import kernel_of; print(kernel_of(sys.argv[1]))' "$apb")
[[ "$grid_kernel" == "$apb_kernel" ]] || fail "the grid names the kernel '$grid_kernel', apb '$apb_kernel'"

# 1. the backbone: meta-training unit, provenance attributes, adapt reads it unchanged;
# run --commit refuses results outside git, then commits the unit's paths alone
if "${repro[@]}" run --minutes 5 --only meta-train --commit > "$work/run0.log" 2>&1 ||
   ! grep -q -- "--commit: $work/results is not in a git work tree" "$work/run0.log"; then
  cat "$work/run0.log"; fail "run --commit outside a git work tree was not refused by name"
fi
export GIT_AUTHOR_NAME=t GIT_AUTHOR_EMAIL=t@example.org GIT_COMMITTER_NAME=t \
       GIT_COMMITTER_EMAIL=t@example.org
git init -q "$work" && touch "$work/staged" && git -C "$work" add staged
"${repro[@]}" run --minutes 5 --only meta-train --commit > "$work/run1.log"
backbone="$work/backbones/test-cheetah-vel.h5"
[[ "$(state_of meta-train/test-cheetah-vel)" == done ]] || fail "meta-training unit not done"
committed="$(git -C "$work" show --name-only --format=%s HEAD)"
grep -q "^results: meta-train/test-cheetah-vel (.* kernel, [0-9]* cores; binary of test)$" \
  <<< "$committed" || fail "no commit of the unit: $committed"
for f in backbones/test-cheetah-vel.h5 results/meta-train/test-cheetah-vel/curve.csv \
         "results/calibration/.*\.json"; do
  grep -qx "$f" <<< "$committed" || fail "$f not in the unit's commit: $committed"
done
! grep -q "^runs/\|^staged$" <<< "$committed" || fail "the unit's commit took other paths"
[[ "$(git -C "$work" diff --cached --name-only)" == staged ]] || fail "the staged file was touched"
/usr/bin/python3 - "$backbone" "$work/plain.h5" <<'PY'
import shutil, sys
import h5py
shutil.copy(sys.argv[1], sys.argv[2])
with h5py.File(sys.argv[2], "r+") as f:
    names = [k for k in f.attrs if k.startswith("provenance_")]
    assert {"provenance_command", "provenance_commit", "provenance_steps",
            "provenance_meta_train", "provenance_curve_returns"} <= set(names), names
    for k in names:
        del f.attrs[k]
PY
adapt=(adapt --preset test-cheetah-vel --seeds 2 --seed 1 --explore param --steps 800)
"$apb" "${adapt[@]}" --backbone "$backbone" --out "$work/with" > /dev/null 2>&1
"$apb" "${adapt[@]}" --backbone "$work/plain.h5" --out "$work/without" > /dev/null 2>&1
cmp "$work/with/curve.csv" "$work/without/curve.csv" || fail "provenance attributes changed adapt"
echo "reproduce_test: apb adapt reads a backbone with provenance exactly as without"
# apb adapt itself refuses a backbone meta-trained for another preset, by name
sed 's/^steps = 400/steps = 500/' "$root/data/presets/test-cheetah-vel.toml" > "$work/other.toml"
if "$apb" adapt --preset "$work/other.toml" --backbone "$backbone" --steps 400 \
     --out "$work/mismatch" > "$work/mismatch.log" 2>&1; then
  fail "apb adapt accepted a backbone of another preset"
fi
grep -q "meta-trained for another experiment than preset $work/other.toml (\[meta_train\]: steps = 400 in the backbone, 500 in the preset)" \
  "$work/mismatch.log" || { cat "$work/mismatch.log"; fail "the refusal does not name the difference"; }
"$apb" adapt --preset "$work/other.toml" --backbone "$backbone" --steps 400 --any-backbone \
  --out "$work/mismatch" > /dev/null 2>&1 || fail "--any-backbone did not adapt it"
echo "reproduce_test: apb adapt refuses a backbone of another preset unless --any-backbone"
# one unit alone, its meta-training done earlier (outside the --only selection)
"${repro[@]}" run --minutes 5 --only test-cheetah-dir/apb-action/seed1 > "$work/one.log"
[[ "$(state_of test-cheetah-dir/apb-action/seed1)" == done ]] || fail "--only UNIT did not run it"

kill_unit() {  # kill_unit UNIT FILE LOG [STATUS]: runs UNIT, SIGKILLs it and its apb once FILE
  # exists (stopped first, while `status` writes STATUS, if given)
  setsid "${repro[@]}" run --minutes 5 --only "$1" > "$3" 2>&1 &
  local pid=$!
  for _ in $(seq 1000); do
    [[ -f "$2" ]] && break
    sleep 0.01
  done
  local child  # apb, in a session of its own (runner.run_apb), so not in the run's group
  child="$(pgrep -P "$pid" || true)"
  if [[ -n "${4:-}" ]]; then
    kill -STOP -- "-$pid" $child 2>/dev/null || true
    "${repro[@]}" status --only "$1" --no-calibrate > "$4"
  fi
  kill -KILL -- "-$pid" $child 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  for _ in $(seq 500); do  # up to 5 s for apb to end and free the lock (a zombie has freed it)
    [[ -n "$child" && "$(cut -d' ' -f3 "/proc/$child/stat" 2>/dev/null)" =~ ^[^Z]$ ]] || break
    sleep 0.01
  done
  [[ -f "$2" ]] || { cat "$3"; fail "no $2 was written for $1"; }
}

# 2. SIGKILL mid-run: partial, then resumed to the uninterrupted curve
unit=test-cheetah-vel/scratch-param/seed1
kill_unit "$unit" "$work/runs/$unit/checkpoint.h5" "$work/killed.log" "$work/running.log"
[[ -f "$work/results/$unit/done" ]] && fail "the unit finished before it could be killed"
grep -Eq "$unit +running .* since [0-9T:-]+Z: (step [0-9]+ of [0-9]+ \([0-9]+%\)|starting), its checkpoint at step [0-9]+" \
  "$work/running.log" || { cat "$work/running.log"; fail "status does not show the running unit"; }
[[ "$(state_of "$unit")" == partial ]] || fail "a killed unit is not reported partial"
"${repro[@]}" run --minutes 5 --only "$unit" > "$work/resumed.log"
grep -q "resuming from" "$work/resumed.log" || fail "the killed unit was not resumed"
[[ "$(state_of "$unit")" == done ]] || fail "the resumed unit is not done"
"$apb" adapt --scratch --preset test-cheetah-vel --seeds 2 --seed 1 --explore param \
  --checkpoint-every 200 --out "$work/direct" > /dev/null 2>&1
cmp "$work/direct/curve.csv" "$work/results/$unit/curve.csv" || fail "resumed curve differs"
grep -q '"killed_attempts": 1' "$work/results/$unit/unit.json" || fail "the kill is not recorded"
echo "reproduce_test: killed unit reported partial, resumed, same curve as a run never stopped"

# 3. a folder without a valid manifest is partial and redone
rm "$work/results/$unit/done"
[[ "$(state_of "$unit")" == partial ]] || fail "a folder without 'done' is not partial"
"${repro[@]}" run --minutes 5 --only "$unit" > /dev/null
echo tampered >> "$work/results/$unit/curve.csv"
"${repro[@]}" status --units > "$work/status.log"
grep -q "curve.csv does not match its checksum" "$work/status.log" || fail "a changed file is not named"
"${repro[@]}" run --minutes 5 --only "$unit" > /dev/null
cmp "$work/direct/curve.csv" "$work/results/$unit/curve.csv" || fail "the redone unit differs"
echo "reproduce_test: units without a valid manifest are partial and redone"

# 4. a backbone whose provenance does not match the preset is refused by name
cp "$backbone" "$work/good.h5"
/usr/bin/python3 - "$backbone" <<'PY'
import sys
import h5py
with h5py.File(sys.argv[1], "r+") as f:
    text = f.attrs["provenance_meta_train"]
    text = text.decode() if isinstance(text, bytes) else text
    f.attrs["provenance_meta_train"] = text.replace("steps = 400", "steps = 300")
PY
if "${repro[@]}" check-backbone "$backbone" --experiment test-cheetah-dir > "$work/bad.log" 2>&1
then fail "a mismatching backbone was accepted"; fi
grep -q "refused: .*test-cheetah-vel.h5.*steps = 300 in the backbone, 400 in the preset" \
  "$work/bad.log" || { cat "$work/bad.log"; fail "the refusal does not name the key"; }
"${repro[@]}" status --units > "$work/status.log"
grep -q "meta-train/test-cheetah-vel *stale .*does not match preset" "$work/status.log" ||
  fail "the meta-training unit of a changed backbone is not stale"
grep -q "test-cheetah-dir/apb-param/seed2 *blocked .*backbone refused: " "$work/status.log" ||
  fail "APB units of a refused backbone are not blocked"
cp "$work/good.h5" "$backbone"
echo "reproduce_test: a backbone that does not match its preset is refused by name"

# 5. a meta-training run made outside the grid, imported: the same backbone as the grid's own
imp=("$root/scripts/reproduce" --grid test --results "$work/imp/results"
     --backbones "$work/imp/backbones" --work "$work/imp/runs")
meta=(meta-train --preset test-cheetah-vel --tasks 3 --seed 1)
(cd "$work" && "$apb" "${meta[@]}" --out outside > outside.log 2>&1)
head -n 3 "$work/outside.log" > "$work/cut.log"
expect_refusal "no 'final evaluation at step 400' line" "${imp[@]}" import-backbone \
  "$work/outside" --experiment test-cheetah-dir --commit test --log "$work/cut.log"
"${imp[@]}" import-backbone "$work/outside" --experiment test-cheetah-dir --commit test \
  --log "$work/outside.log" > /dev/null
expect_refusal "already a finished unit" "${imp[@]}" import-backbone "$work/outside" \
  --experiment test-cheetah-dir --commit test --log "$work/outside.log"
(cd "$work" && "$apb" "${meta[@]}" --set eval_episodes=2 --out other > other.log 2>&1)
expect_refusal "it overrides the preset with --set" "${imp[@]}" import-backbone "$work/other" \
  --experiment test-cheetah-vel --commit test --log "$work/other.log"
/usr/bin/python3 - "$backbone" "$work/imp/backbones/test-cheetah-vel.h5" <<'PY'
import sys
import h5py
import numpy as np
a, b = (h5py.File(p, "r") for p in sys.argv[1:3])
names = []
a.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
for n in names:
    assert np.array_equal(a[n][()], b[n][()]), f"imported backbone differs in {n}"
assert b.attrs["provenance_imported_from"], "no provenance_imported_from"
PY
"${imp[@]}" status --units --no-calibrate > "$work/status.log"
grep -q "meta-train/test-cheetah-vel *done" "$work/status.log" ||
  fail "the imported meta-training unit is not done"
# no calibration read: the minutes cover the units with a rate and say how many lack one
grep -Eq "^unfinished: .* for [0-9]+ unit\(s\) on this machine; [1-9][0-9]* more not known yet" \
  "$work/status.log" || { tail -3 "$work/status.log"; fail "status hides the units it has no rate for"; }
echo "reproduce_test: an outside run imports as the grid's unit; unfinished or changed runs are refused"

# 6. Meta-DT: the data unit (stage 0; its medium checkpoints kept), then a unit killed in
# stage 2 continues there
"${repro[@]}" run --minutes 5 --only meta-dt-data > /dev/null
data="$work/runs/meta-dt-data/test-cheetah-vel"
[[ -f "$work/results/meta-dt-data/test-cheetah-vel/medium.h5" ]] || fail "the data unit kept no medium.h5"
unit=test-cheetah-vel/meta-dt/seed1
kill_unit "$unit" "$data/seed1/train/checkpoint.h5" "$work/mdt-killed.log"
[[ -f "$data/seed1/world-model/world_model.h5" ]] || fail "stage 2 ran before stage 1"
[[ "$(state_of "$unit")" == partial ]] || fail "a killed Meta-DT unit is not partial"
"${repro[@]}" run --minutes 5 --only "$unit" > "$work/mdt-resumed.log"
grep -q "$unit: world-model done in" "$work/mdt-resumed.log" || fail "stage 1 ran again"
grep -q "$unit: train: resuming from" "$work/mdt-resumed.log" || fail "stage 2 was not resumed"
"$apb" meta-dt train --preset "$root/data/presets/meta_dt/test-cheetah-vel.toml" --data "$data/data" \
  --world-model "$data/seed1/world-model/world_model.h5" --seed 1 --reduced --checkpoint-every 200 \
  --out "$work/mdt-direct" > /dev/null 2>&1 || fail "meta-dt train outside the grid"
cmp "$work/mdt-direct/curve.csv" "$work/results/$unit/dt_curve.csv" || fail "resumed stage 2 differs"
# the second experiment of the family shares stages 1 and 2 of its seed; its test is its own
"${repro[@]}" run --minutes 5 --only test-cheetah-dir/meta-dt > "$work/mdt-dir.log"
grep -q "train done in $data/seed1/train" "$work/mdt-dir.log" || fail "stage 2 not shared"
grep -q -- "--family cheetah-dir --param -1.0" "$work/results/test-cheetah-dir/meta-dt/seed1/command.txt" ||
  fail "test-cheetah-dir's Meta-DT is not tested on cheetah-dir"
# datasets gone (another machine): the data unit says so, the units reading them are blocked;
# its run rolls them out again from the kept medium.h5 (no SAC stage), its record unchanged
cp "$work/results/test-cheetah-dir/meta-dt/seed1/ood_curve.csv" "$work/ood-before.csv"
cp "$work/results/meta-dt-data/test-cheetah-vel/done" "$work/data-done-before"
rm -r "$data" "$work/results/test-cheetah-dir/meta-dt/seed1"
"${repro[@]}" status --units > "$work/status.log"
grep -q "meta-dt-data/test-cheetah-vel *datasets gone .*data/task-000.h5 is missing: .* rolls them out again from .*medium.h5" \
  "$work/status.log" || { cat "$work/status.log"; fail "gone datasets are not named"; }
grep -q "test-cheetah-dir/meta-dt/seed1 *blocked *[0-9.]* min *needs meta-dt-data/test-cheetah-vel (datasets gone)" \
  "$work/status.log" || { cat "$work/status.log"; fail "a unit without its datasets is not blocked"; }
grep -q "test-cheetah-vel/meta-dt/seed1 *done" "$work/status.log" ||
  fail "a finished unit of the same datasets (regenerated bit for bit) is not done"
"${repro[@]}" run --minutes 5 --only meta-dt-data > "$work/mdt-again.log"
grep -q "its datasets rolled out again from .*medium.h5, those of its record" "$work/mdt-again.log" ||
  { cat "$work/mdt-again.log"; fail "the datasets were not rolled out again from medium.h5"; }
[[ ! -e "$data/sac" ]] || fail "the SAC stage ran again beside a kept medium.h5"
cmp "$work/data-done-before" "$work/results/meta-dt-data/test-cheetah-vel/done" ||
  fail "the data unit's record changed"
"${repro[@]}" run --minutes 5 --only test-cheetah-dir/meta-dt > /dev/null
cmp "$work/ood-before.csv" "$work/results/test-cheetah-dir/meta-dt/seed1/ood_curve.csv" ||
  fail "the regenerated datasets gave another test"
[[ "$(state_of meta-dt-data/test-cheetah-vel)" == done ]] || fail "the data unit was not redone"
echo "reproduce_test: Meta-DT resumes at its stage, shares stages 1-2, regenerates lost datasets"

# 7. the rest of the grid, then the figures twice (same document)
"${repro[@]}" run --minutes 5 > "$work/run-all.log"
"${repro[@]}" status > "$work/status.log"
grep -q "44 units: 43 done, 1 not implemented" "$work/status.log" || { cat "$work/status.log"; fail "grid"; }
grep -q "^unfinished: 0.0 min for 0 unit(s) on this machine (" "$work/status.log" ||
  { tail -3 "$work/status.log"; fail "a finished grid has minutes left"; }
# the baselines of the experiment that has their presets: their test on the OOD task kept
for f in maml/seed1/ood_curve.csv cavia/seed1/meta_train.csv pearl/seed1/adaptation.csv \
         varibad/seed1/adaptation.csv varibad/seed1/eval_episodes.csv \
         meta-dt/seed1/ood_curve.csv meta-dt/seed1/wm_curve.csv meta-dt/seed1/dt_curve.csv; do
  [[ -s "$work/results/test-cheetah-vel/$f" ]] || fail "baseline unit file $f missing"
done
for f in medium.csv curve.csv config.toml command.txt; do
  [[ -s "$work/results/meta-dt-data/test-cheetah-vel/$f" ]] || fail "data unit file $f missing"
done
# the only HDF5 files in results/: the meta-trained policies of apb maml and apb pearl (a few
# hundred KB at the presets' sizes), which test-cheetah-dir's units test instead of
# meta-training, and Meta-DT's medium checkpoints (a few MB), which give its datasets again
kept="$(cd "$work/results" && find . -name '*.h5' | sort | tr '\n' ' ')"
[[ "$kept" == "./meta-dt-data/test-cheetah-vel/medium.h5 ./test-cheetah-vel/anil/seed1/policy.h5 ./test-cheetah-vel/cavia/seed1/policy.h5 ./test-cheetah-vel/maml/seed1/policy.h5 ./test-cheetah-vel/pearl/seed1/policy.h5 " ]] ||
  fail "HDF5 files in results/ other than the baselines' policies and Meta-DT's medium checkpoints: $kept"
for v in maml anil cavia pearl; do
  /usr/bin/python3 - "$work/results" "$v" <<'PY' || fail "test-cheetah-dir/$v/seed1 did not test test-cheetah-vel's policy"
import json, os, sys
results, v = sys.argv[1:]
unit = json.load(open(os.path.join(results, "test-cheetah-dir", v, "seed1", "unit.json")))
assert unit["meta_trained_by"] == f"test-cheetah-vel/{v}/seed1", unit
assert unit["policy"]["file"].endswith(f"test-cheetah-vel/{v}/seed1/policy.h5"), unit
folder = os.path.join(results, "test-cheetah-dir", v, "seed1")
assert not os.path.exists(os.path.join(folder, "curve.csv")), "a test-only unit meta-trained"
assert os.path.exists(os.path.join(folder, "adaptation.csv" if v == "pearl" else "ood_curve.csv"))
command = open(os.path.join(folder, "command.txt")).read()
assert "--policy" in command and "cheetah-dir" in command, command
PY
done
# scripts/pearl_in_distribution: the unit's policy on 40 goals of its training range, the
# preset's 2 episodes each; one row of episode means per policy; a unit of another method refused
pid="$work/pearl-in-distribution"
OUT="$pid" "$root/scripts/pearl_in_distribution" "$work/results/test-cheetah-vel/pearl/seed1" \
  > "$work/pid.log" 2>&1 || fail "scripts/pearl_in_distribution failed: $(tail -3 "$work/pid.log")"
[[ $(ls -d "$pid"/step*/ | wc -l) == 1 && $(wc -l < "$pid"/step*/adaptation.csv) == 81 ]] ||
  fail "scripts/pearl_in_distribution: not one test of 40 goals x 2 episodes"
grep -qE '^[0-9]+ \| -?[0-9.]+ \| -?[0-9.]+$' "$pid/summary.txt" ||
  fail "scripts/pearl_in_distribution: no row of episode means in $(cat "$pid/summary.txt")"
if "$root/scripts/pearl_in_distribution" "$work/results/test-cheetah-vel/maml/seed1" \
     > /dev/null 2> "$work/pid-err.log"; then fail "a MAML unit passed for a PEARL one"; fi
grep -q "maml/seed1: not a PEARL unit" "$work/pid-err.log" || fail "unclear refusal: $(cat "$work/pid-err.log")"
marker="$(grep -o '<!-- BEGIN scripts/figures[^>]*-->' "$root/scripts/figures")"
printf '# t\n%s\n<!-- END scripts/figures -->\n' "$marker" > "$work/doc.md"
figures=("$root/scripts/figures" --grid test --results "$work/results" --doc "$work/doc.md"
         --figures "$work/fig")
"${figures[@]}" > /dev/null
cp "$work/doc.md" "$work/doc1.md"
"${figures[@]}" --check || fail "a second scripts/figures gives another document"
grep -q "The paper's claim .* 4 seeds: \*\*" "$work/doc.md" || fail "no verdict in the document"
for row in "| MAML-TRPO | 1 | " "| ANIL | 1 | " "| CAVIA | 1 | " "| PEARL | 1 | " "| VariBAD | 1 | "; do
  grep -qF -- "$row" "$work/doc.md" || fail "no Figure 5 row '$row'"
done
[[ $(grep -c "^| Meta-DT | 1 | .* → .* after 600 OOD steps | 300 world-model and 1,000 transformer updates" \
     "$work/doc.md") == 2 ]] || fail "no Figure 5 row of Meta-DT on both experiments"
for f in repro_fig4.png repro_fig4_both.png repro_fig5.png repro_fig6.png repro_fig7.png repro_meta.png; do
  [[ -s "$work/fig/$f" ]] || fail "figure $f not written"
done
echo "reproduce_test: passed"
