#!/usr/bin/env bash
# apb pearl killed with SIGKILL after a checkpoint and continued with `apb pearl --resume DIR`
# ends with exactly the curve, the adaptation file and the policy of the run never stopped.
#   pearl_resume_test.sh PATH_TO_APB
set -euo pipefail
apb="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
small_pearl_preset 12 > "$work/small.toml"
args=(pearl --preset "$work/small.toml" --checkpoint-every 2 --seed 3)

"$apb" "${args[@]}" --threads 2 --out "$work/full" > "$work/full.log" 2>&1 ||
  { cat "$work/full.log"; fail "the uninterrupted run failed"; }
start_and_kill "$work/a"
"$apb" pearl --resume "$work/a" > "$work/a.resumed.log" 2>&1 ||
  { cat "$work/a.resumed.log"; fail "the resume failed"; }
grep -q "resumed from" "$work/a.resumed.log" || fail "the resume did not load the checkpoint"
for f in curve.csv adaptation.csv; do
  cmp "$work/full/$f" "$work/a/$f" || fail "$f differs after the resume"
done
/usr/bin/python3 "$(dirname "$0")/same_h5_datasets.py" "$work/full/policy.h5" "$work/a/policy.h5"
echo "pearl_resume_test: passed"
