#!/usr/bin/env bash
# apb pearl --policy FILE (no meta-training: one evaluation of FILE's actor and encoder on the
# test tasks) gives the final evaluation of the run that wrote FILE bit for bit, at another
# thread count; it accepts another test but refuses other meta-training settings, a file
# without its record, --resume and a directory holding a run.
#   pearl_test_only_test.sh PATH_TO_APB
set -euo pipefail
apb="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/../shell_lib.sh"
small_pearl_preset 4 > "$work/small.toml"
args=(pearl --preset "$work/small.toml" --seed 3)
other_seed=(pearl --preset "$work/small.toml" --seed 4)
"$apb" "${args[@]}" --threads 2 --out "$work/full" > "$work/full.log" 2>&1 ||
  { cat "$work/full.log"; fail "the full run failed"; }

# the final evaluation's rows of the full run (the largest train_env_steps)
final_rows() {
  /usr/bin/python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
last = max(int(r["train_env_steps"]) for r in rows)
print("\n".join(",".join(r.values()) for r in rows if int(r["train_env_steps"]) == last))
PY
}
"$apb" "${args[@]}" --threads 1 --policy "$work/full/policy.h5" --out "$work/t" > "$work/t.log" 2>&1 ||
  { cat "$work/t.log"; fail "the test-only run failed"; }
[[ "$(final_rows "$work/full/adaptation.csv")" == "$(tail -n +2 "$work/t/adaptation.csv")" ]] ||
  { final_rows "$work/full/adaptation.csv"; cat "$work/t/adaptation.csv"; fail "the test differs from the final evaluation"; }
[[ "$(final_rows "$work/full/adaptation.csv" | wc -l)" == 6 ]] || fail "expected 2 tasks x 3 episodes"
[[ ! -e "$work/t/curve.csv" && ! -e "$work/t/policy.h5" ]] || fail "a test-only run wrote training files"
grep -q "no meta-training" "$work/t.log" || fail "the log does not say that nothing was meta-trained"

# another test: its own tasks and episodes
"$apb" "${args[@]}" --set "test_params=[0.9]" --set eval_episodes=2 --policy "$work/full/policy.h5" \
  --out "$work/t1" > "$work/t1.log" 2>&1 || { cat "$work/t1.log"; fail "another test was refused"; }
[[ "$(tail -n +2 "$work/t1/adaptation.csv" | cut -d, -f2 | sort -u)" == 0.9 ]] || fail "not the other test's task"
[[ "$(tail -n +2 "$work/t1/adaptation.csv" | wc -l)" == 2 ]] || fail "not the other test's 2 episodes"

expect_refusal "meta-trained with other settings than this run's ([pearl] 'latent" \
  "$apb" "${args[@]}" --set pearl.latent=3 --policy "$work/full/policy.h5" --out "$work/r1"
expect_refusal "'seed = 3' there, 'seed = 4' here" \
  "$apb" "${other_seed[@]}" --policy "$work/full/policy.h5" --out "$work/r2"
expect_refusal "nothing to --resume" "$apb" pearl --policy "$work/full/policy.h5" --resume "$work/full"
expect_refusal "already holds a run" "$apb" "${args[@]}" --policy "$work/full/policy.h5" --out "$work/full"
cp "$work/full/policy.h5" "$work/old.h5"
/usr/bin/python3 -c "import h5py, sys; del h5py.File(sys.argv[1], 'r+').attrs['pearl_meta_training']" "$work/old.h5"
expect_refusal "no attribute 'pearl_meta_training'" \
  "$apb" "${args[@]}" --policy "$work/old.h5" --out "$work/r3"
echo "pearl_test_only_test: passed"
