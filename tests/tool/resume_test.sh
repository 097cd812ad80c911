#!/usr/bin/env bash
# A training run killed with SIGKILL after a checkpoint and continued with --resume ends with
# exactly the curve and policy of the same run never stopped: resumed with the run's own
# command line (`apb td3 --resume DIR`), and resumed with the flags given again but another
# thread count. Bad resumes are refused with clear errors and change nothing.
#   resume_test.sh PATH_TO_APB [td3|sac]
set -euo pipefail
apb="$1"
cmd="${2:-td3}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
cat > "$work/small.toml" <<TOML
[$cmd]
hidden = [32, 32]
batch_size = 32
TOML
args=($cmd --preset "$work/small.toml" --family point-reach --param 1.0 --seeds 2 --steps 4000
      --start-steps 300 --eval-every 400 --checkpoint-every 400 --seed 3)

"$apb" "${args[@]}" --threads 2 --out "$work/full" > "$work/full.log" 2>&1

# starts the run in $1 and kills it once its first checkpoint exists

# the resumed run in $1 must end exactly like the uninterrupted one
same_as_full() {
  grep -q "resumed from" "$1.resumed.log" || fail "resume in $1 did not load the checkpoint"
  cmp "$work/full/curve.csv" "$1/curve.csv" || {
    diff "$work/full/curve.csv" "$1/curve.csv" | head; fail "curves differ in $1"; }
  /usr/bin/python3 "$(dirname "$0")/same_h5_datasets.py" "$work/full/policy.h5" "$1/policy.h5"
}

start_and_kill "$work/a"
"$apb" "$cmd" --resume "$work/a" > "$work/a.resumed.log" 2>&1 || {
  cat "$work/a.resumed.log"; fail "resume of $work/a failed"; }
same_as_full "$work/a"
# machines.txt keeps one line per stretch of the run: where it started and where it resumed
[[ $(grep -c "started at step 0: apb .*; cpu: .*; gemm: " "$work/a/machines.txt") == 1 &&
   $(grep -c " resumed at step [1-9][0-9]*: apb " "$work/a/machines.txt") == 1 ]] ||
  { cat "$work/a/machines.txt"; fail "machines.txt does not record the start and the resume"; }

start_and_kill "$work/b"
"$apb" "${args[@]}" --threads 1 --resume "$work/b" > "$work/b.resumed.log" 2>&1 || {
  cat "$work/b.resumed.log"; fail "resume of $work/b at 1 thread failed"; }
same_as_full "$work/b"

# a finished run extended to a larger budget equals the longer run (4000 is a multiple of
# --eval-every, so the shorter curve has no extra final point)
longer=("${args[@]}")
longer[10]=4800  # --steps
[[ "${longer[9]}" == --steps ]] || fail "argument layout changed"
"$apb" "${longer[@]}" --threads 2 --out "$work/long" > "$work/long.log" 2>&1
"$apb" "$cmd" --resume "$work/a" --steps 4800 > "$work/a.extended.log" 2>&1 || {
  cat "$work/a.extended.log"; fail "extending $work/a failed"; }
grep -q "resumed from .* at step 4000" "$work/a.extended.log" || fail "extension did not start at 4000"
cmp "$work/long/curve.csv" "$work/a/curve.csv" || fail "the extended run differs from the longer one"
grep -qx 4800 "$work/a/command.txt" || fail "command.txt does not record the extended budget"
echo "resume_test: extended run equals the longer run"

# bad resumes: a directory that is no run, another command's run, another configuration
expect_refusal "command.txt not found" "$apb" "$cmd" --resume "$work/nothing"
expect_refusal "made by 'apb $cmd'" "$apb" meta-train --resume "$work/full"
cp "$work/full/command.txt" "$work/command.before"
cp "$work/full/config.toml" "$work/config.before"
seed3=("${args[@]}")
args[-1]=4
expect_refusal "different run configuration: 'seed = 3' in the checkpoint, 'seed = 4' now" \
  "$apb" "${args[@]}" --resume "$work/full"
# the refused resume rewrote nothing: the run still continues with its own command line
cmp -s "$work/command.before" "$work/full/command.txt" || fail "a refused resume changed command.txt"
cmp -s "$work/config.before" "$work/full/config.toml" || fail "a refused resume changed config.toml"
"$apb" "$cmd" --resume "$work/full" --steps 4400 > "$work/full.extended.log" 2>&1 || {
  cat "$work/full.extended.log"; fail "a correct resume after a refused one failed"; }
# a fresh run does not mix with the run already in --out
expect_refusal "already holds a run" "$apb" "${seed3[@]}" --out "$work/full"
seed3[10]=400  # --steps
"$apb" "${seed3[@]}" --out "$work/full" --overwrite > "$work/over.log" 2>&1 ||
  { cat "$work/over.log"; fail "--overwrite did not replace the run"; }
[[ ! -f "$work/full/checkpoint.h5" || "$work/full/checkpoint.h5" -nt "$work/full.extended.log" ]] ||
  fail "--overwrite kept the old checkpoint"
echo "resume_test: passed"
