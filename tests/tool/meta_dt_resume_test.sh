#!/usr/bin/env bash
# apb meta-dt on two point-reach datasets made by `apb collect`: both stages run, and each,
# killed with SIGKILL after a checkpoint and continued with --resume, ends with exactly the
# loss curve and model file of the same stage never stopped (at 2 threads, and resumed at 1);
# the test stage then runs on an unseen goal with the same bits on 1 and 2 threads.
#   meta_dt_resume_test.sh PATH_TO_APB
set -euo pipefail
apb="$1"
here="$(cd "$(dirname "$0")" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"

# the datasets: one policy, two tasks (goals), 6 episodes of 30 steps each
cat > "$work/td3.toml" <<'TOML'
[td3]
hidden = [16, 16]
batch_size = 16
TOML
"$apb" td3 --preset "$work/td3.toml" --family point-reach --param 1.0 --steps 200 \
  --start-steps 100 --eval-every 200 --eval-episodes 1 --seed 3 --out "$work/td3" \
  > "$work/td3.log" 2>&1 || { cat "$work/td3.log"; fail "td3"; }
mkdir "$work/data"
for p in 0.5 2.5; do
  "$apb" collect --policy "$work/td3/policy.h5" --param "$p" --transitions 180 --horizon 30 \
    --envs 2 --seed 4 --out "$work/data/task-$p.h5" > /dev/null ||
    fail "collect of task $p"
done

preset=(--preset test-point-reach --data "$work/data" --checkpoint-every 200)

# run_stage STAGE DIR [flags...]: the uninterrupted run
run_stage() {
  local stage="$1" dir="$2"; shift 2
  "$apb" meta-dt "$stage" "${preset[@]}" "$@" --threads 2 --out "$dir" > "$dir.log" 2>&1 || {
    cat "$dir.log"; fail "meta-dt $stage in $dir failed"; }
  grep -q "final loss" "$dir.log" || { cat "$dir.log"; fail "no final loss from $stage"; }
  head -1 "$dir/curve.csv" | grep -qx "step,learner,loss" || fail "$dir/curve.csv is not a loss curve"
}

kill_stage() {  # kill_stage STAGE DIR FULL_DIR [flags...]
  local stage="$1" dir="$2" full="$3"; shift 3
  kill_once_exists "$dir/checkpoint.h5" "$dir.log" \
    "$apb" meta-dt "$stage" "${preset[@]}" "$@" --threads 2 --out "$dir"
  if cmp -s "$full/curve.csv" "$dir/curve.csv" 2>/dev/null; then
    fail "the run finished before it could be killed; nothing was tested"
  fi
}

same_as() {  # same_as FULL DIR MODEL_FILE
  grep -q "resumed from" "$2.resumed.log" || fail "resume in $2 did not load the checkpoint"
  cmp "$1/curve.csv" "$2/curve.csv" || {
    diff "$1/curve.csv" "$2/curve.csv" | head; fail "curves differ in $2"; }
  cmp "$1/$3" "$2/$3" > /dev/null ||
    /usr/bin/python3 "$here/same_h5_datasets.py" "$1/$3" "$2/$3"
}

# stage 1
# the preset's 4000 updates
run_stage world-model "$work/wm"
kill_stage world-model "$work/wm-a" "$work/wm"
"$apb" meta-dt --resume "$work/wm-a" --threads 1 > "$work/wm-a.resumed.log" 2>&1 || {
  cat "$work/wm-a.resumed.log"; fail "resume of stage 1 failed"; }
same_as "$work/wm" "$work/wm-a" world_model.h5

# stage 2 on stage 1's world model; the prompt is used after update 20 (warm_train)
dt_budget=(--world-model "$work/wm/world_model.h5")  # 1500 updates
run_stage train "$work/dt" "${dt_budget[@]}"
kill_stage train "$work/dt-a" "$work/dt" "${dt_budget[@]}"
"$apb" meta-dt --resume "$work/dt-a" > "$work/dt-a.resumed.log" 2>&1 || {
  cat "$work/dt-a.resumed.log"; fail "resume of stage 2 failed"; }
same_as "$work/dt" "$work/dt-a" policy.h5
kill_stage train "$work/dt-b" "$work/dt" "${dt_budget[@]}"
"$apb" meta-dt --resume "$work/dt-b" --threads 1 > "$work/dt-b.resumed.log" 2>&1 || {
  cat "$work/dt-b.resumed.log"; fail "resume of stage 2 at 1 thread failed"; }
same_as "$work/dt" "$work/dt-b" policy.h5

# the test stage on an unseen goal: zero-shot then 3 prompted episodes, the same on 1 and 2 threads
test_args=(meta-dt test --preset test-point-reach --policy "$work/dt/policy.h5"
           --world-model "$work/wm/world_model.h5" --family point-reach --param 1.5
           --episodes 4 --horizon 30 --seed 2)
"$apb" "${test_args[@]}" --threads 2 --out "$work/ood2" > "$work/ood2.log" 2>&1 || {
  cat "$work/ood2.log"; fail "meta-dt test failed"; }
"$apb" "${test_args[@]}" --threads 1 --out "$work/ood1" > /dev/null 2>&1 || fail "meta-dt test at 1 thread"
[[ $(wc -l < "$work/ood2/ood_curve.csv") == 5 ]] ||
  fail "ood_curve.csv does not hold 4 episodes"
cmp "$work/ood1/ood_curve.csv" "$work/ood2/ood_curve.csv" || fail "the test stage differs on 1 and 2 threads"

# a missing world model is refused, naming the flag
if "$apb" meta-dt train --preset test-point-reach --data "$work/data" --out "$work/x" \
    > "$work/x.log" 2>&1; then fail "train without --world-model ran"; fi
grep -q -- "--world-model" "$work/x.log" || { cat "$work/x.log"; fail "no --world-model in the error"; }
echo "meta_dt_resume_test: passed"
