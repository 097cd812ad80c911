#!/usr/bin/env bash
# apb meta-dt collect (stage 0) on the tiny test preset: a SAC per point-reach goal, each goal's
# medium dataset, read by stages 1 and 2; a run SIGKILLed during its SAC stage and continued
# with --resume (at 1 thread), runs whose datasets were lost or half-written, and a run of only
# a kept medium.h5 (--medium: no SAC stage) end with the datasets of the run
# never stopped (at 2 threads); stages 1 and 2 run their --reduced budget; bad input is refused
# by name.
#   meta_dt_collect_test.sh PATH_TO_APB
set -euo pipefail
apb="$1"
here="$(cd "$(dirname "$0")" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"

# long enough a SAC stage (3000 steps, evaluations every 150) to be killed during it
stage0=(meta-dt collect --preset test-point-reach --sac-steps 3000 --checkpoint-every 300)

"$apb" "${stage0[@]}" --threads 2 --out "$work/full" > "$work/full.log" 2>&1 || {
  cat "$work/full.log"; fail "stage 0"; }
[[ -f "$work/full/sac/policies/step-0.h5" && -f "$work/full/sac/policies/step-3000.h5" ]] ||
  fail "no policy file at every evaluation"
[[ $(wc -l < "$work/full/medium.csv") == 3 ]] || fail "medium.csv does not hold 2 tasks"
/usr/bin/python3 - "$work/full" <<'PY' || fail "the datasets are not what the preset asks for"
import csv, sys
import h5py, numpy as np
d = sys.argv[1]
rows = list(csv.DictReader(open(f"{d}/medium.csv")))
for k, row in enumerate(rows):
    f = h5py.File(f"{d}/data/task-{k:03d}.h5", "r")
    assert f["rewards"].shape == (180,), f["rewards"].shape     # 6 episodes x 30 steps
    assert not f["terminals"][()].any()                          # episodes never terminate
    assert list(f["episode_starts"][()]) == list(range(0, 180, 30))
    assert float(f.attrs["task_param"]) == float(row["param"])
    source = f.attrs["policy_source"]
    source = source.decode() if isinstance(source, bytes) else source
    assert source == (f"medium.h5 (sac) learner {k}, sampled actions: the checkpoint of SAC "
                      f"step {row['checkpoint_step']}"), source  # no path of the run's
    medium = h5py.File(f"{d}/medium.h5", "r")
    assert int(medium.attrs["policy_num_tasks"]) == 2 and int(medium.attrs["medium_sac_steps"]) == 3000
    # learner k of medium.h5 is learner k of the chosen step's policy file
    step = h5py.File(f"{d}/sac/policies/step-{row['checkpoint_step']}.h5", "r")
    for name, w in step["actor/params"].items():
        block = w.shape[0] // 2
        assert np.array_equal(medium["actor/params"][name][k * block:(k + 1) * block],
                              w[k * block:(k + 1) * block]), name
    returns = f["rewards"][()].reshape(6, 30).sum(axis=1)
    assert abs(returns.mean() - float(row["data_mean_return"])) < 1e-3 * max(1, abs(returns.mean()))
    # the chosen checkpoint is the one nearest halfway from the first to the final return
    curve = list(csv.DictReader(open(f"{d}/sac/curve.csv")))
    evals = [(int(r["step"]), float(r["return"])) for r in curve if int(r["learner"]) == k]
    first, final = evals[0][1], evals[-1][1]
    target = first + 0.5 * (final - first)
    best = min(evals, key=lambda e: (abs(e[1] - target), e[0]))
    assert best[0] == int(row["checkpoint_step"]), (best, row)
PY

# stages 1 and 2 read the datasets
mdt=(--preset test-point-reach --data "$work/full/data" --threads 2)
"$apb" meta-dt world-model "${mdt[@]}" --updates 200 --eval-every 100 --out "$work/wm" \
  > "$work/wm.log" 2>&1 || { cat "$work/wm.log"; fail "stage 1 on stage 0's datasets"; }
"$apb" meta-dt train "${mdt[@]}" --world-model "$work/wm/world_model.h5" --updates 50 \
  --eval-every 25 --out "$work/dt" > "$work/dt.log" 2>&1 || {
  cat "$work/dt.log"; fail "stage 2 on stage 0's datasets"; }

# --reduced: the preset's reduced budget of each stage (4 epochs of 360 transitions in
# minibatches of 64: 23 world-model updates), refused by name where the preset has none
"$apb" meta-dt world-model "${mdt[@]}" --reduced --set reduced_world_model_epochs=4 \
  --eval-every 10 --out "$work/wm-reduced" > "$work/wm-reduced.log" 2>&1 || {
  cat "$work/wm-reduced.log"; fail "stage 1 --reduced"; }
grep -q "final loss at step 23:" "$work/wm-reduced.log" || fail "stage 1 --reduced: not 23 updates"
"$apb" meta-dt train "${mdt[@]}" --world-model "$work/wm/world_model.h5" --reduced \
  --set reduced_train_updates=30 --eval-every 10 --out "$work/dt-reduced" > "$work/dt-reduced.log" 2>&1 || {
  cat "$work/dt-reduced.log"; fail "stage 2 --reduced"; }
grep -q "final loss at step 30:" "$work/dt-reduced.log" || fail "stage 2 --reduced: not 30 updates"
expect_refusal "the preset has no meta_dt.reduced_train_updates" "$apb" meta-dt train "${mdt[@]}" \
  --world-model "$work/wm/world_model.h5" --reduced --out "$work/dt-x"

same_data() {  # same_data DIR: DIR/data holds the uninterrupted run's datasets
  for k in 000 001; do
    /usr/bin/python3 "$here/same_h5_datasets.py" "$work/full/data/task-$k.h5" "$1/data/task-$k.h5" ||
      fail "$1/data/task-$k.h5 differs from the uninterrupted run's"
  done
  cmp "$work/full/medium.csv" "$1/medium.csv" || fail "$1/medium.csv differs"
}

# SIGKILL once the SAC stage has written a checkpoint, then --resume at 1 thread
kill_once_exists "$work/a/sac/checkpoint.h5" "$work/a.log" \
  "$apb" "${stage0[@]}" --threads 2 --out "$work/a"
[[ ! -f "$work/a/sac/finished.txt" ]] || fail "the run finished before it could be killed"
grep -qF "continue a stopped run with apb meta-dt --resume $work/a)" "$work/a.log" ||
  fail "the progress header names another resume command"
"$apb" meta-dt --resume "$work/a" --threads 1 > "$work/a.resumed.log" 2>&1 || {
  cat "$work/a.resumed.log"; fail "resume of stage 0"; }
grep -q "resumed from" "$work/a.resumed.log" || fail "the SAC stage did not resume from its checkpoint"
same_data "$work/a"

# a run stopped while writing its datasets: one lost, one half-written (a .partial file)
rm "$work/a/data/task-001.h5" "$work/a/medium.csv"
echo "half" > "$work/a/data/task-001.h5.partial"
"$apb" meta-dt --resume "$work/a" > "$work/a.resumed2.log" 2>&1 || {
  cat "$work/a.resumed2.log"; fail "resume of the datasets"; }
grep -q "no SAC stage needed" "$work/a.resumed2.log" || fail "the finished SAC stage ran again"
[[ ! -e "$work/a/data/task-001.h5.partial" ]] || fail "the partial dataset was left behind"
same_data "$work/a"

# --medium: a kept medium.h5 (what scripts/reproduce keeps) gives the datasets again, no SAC
cp "$work/full/medium.h5" "$work/kept.h5"
"$apb" "${stage0[@]}" --medium "$work/kept.h5" --out "$work/kept" > "$work/kept.log" 2>&1 || {
  cat "$work/kept.log"; fail "the datasets from a kept medium.h5"; }
[[ ! -e "$work/kept/sac" ]] || fail "a SAC stage ran beside medium.h5"
same_data "$work/kept"
expect_refusal "not the 600 asked for" "$apb" meta-dt collect --preset test-point-reach \
  --sac-steps 600 --medium "$work/kept.h5" --out "$work/kept600"
expect_refusal "comes from a stage-0 run of other settings" "$apb" "${stage0[@]}" --medium \
  "$work/kept.h5" --set 'params=[0.5]' --out "$work/kept1"
/usr/bin/python3 -c 'import sys, h5py
with h5py.File(sys.argv[1], "r+") as f: f.attrs["medium_choices"] = "300,1,2\n"' "$work/kept.h5"
expect_refusal "attribute 'medium_choices': a bad line '300,1,2'" "$apb" "${stage0[@]}" \
  --medium "$work/kept.h5" --out "$work/kept" --overwrite

# refusals, each naming what is wrong
expect_refusal "already holds a run" "$apb" "${stage0[@]}" --out "$work/full"
expect_refusal "differ from the run's" "$apb" meta-dt --resume "$work/a" --sac-steps 3000 \
  --set seed=4
expect_refusal "finished after 3000 steps, not the 600" "$apb" meta-dt --resume "$work/a" \
  --sac-steps 600
expect_refusal "not a meta-dt collect run" "$apb" meta-dt collect --preset test-point-reach \
  --resume "$work/wm"
expect_refusal "collect.episodes" "$apb" "${stage0[@]}" --set episodes=0 --out "$work/x"
echo "meta_dt_collect_test: passed"
