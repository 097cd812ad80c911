#!/usr/bin/env bash
# apb maml killed with SIGKILL after a checkpoint and continued with --resume ends with exactly
# the files of the same run never stopped (curve, policy, meta-training record, OOD curve),
# resumed with the run's own command line and with another thread count; a budget that is no
# whole number of meta-iterations is refused.
#   maml_resume_test.sh PATH_TO_APB VARIANT
set -euo pipefail
apb="$1"
variant="${2:-maml}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
tiny_maml_preset "$variant" 4000 > "$work/tiny.toml"
args=(maml --variant "$variant" --preset "$work/tiny.toml" --checkpoint-every 400 --seed 3)

"$apb" "${args[@]}" --threads 2 --out "$work/full" > "$work/full.log" 2>&1 ||
  { cat "$work/full.log"; fail "the full run failed"; }


same_as_full() {
  grep -q "resumed from" "$1.resumed.log" || fail "resume in $1 did not load the checkpoint"
  for f in curve.csv meta_train.csv ood_curve.csv; do
    cmp "$work/full/$f" "$1/$f" || { diff "$work/full/$f" "$1/$f" | head; fail "$f differs in $1"; }
  done
  /usr/bin/python3 "$(dirname "$0")/same_h5_datasets.py" "$work/full/policy.h5" "$1/policy.h5"
}

start_and_kill "$work/a"
"$apb" maml --resume "$work/a" > "$work/a.resumed.log" 2>&1 ||
  { cat "$work/a.resumed.log"; fail "resume of $work/a failed"; }
same_as_full "$work/a"

start_and_kill "$work/b"
"$apb" "${args[@]}" --threads 1 --resume "$work/b" > "$work/b.resumed.log" 2>&1 ||
  { cat "$work/b.resumed.log"; fail "resume of $work/b at 1 thread failed"; }
same_as_full "$work/b"

# a budget that is no whole number of meta-iterations is refused by name
if "$apb" "${args[@]}" --steps 150 --out "$work/bad" > "$work/bad.log" 2>&1; then
  fail "an odd budget was accepted"
fi
grep -q "multiple of 2 x rollout_steps" "$work/bad.log" || { cat "$work/bad.log"; fail "no budget error"; }
echo "maml_resume_test ($variant): passed"
