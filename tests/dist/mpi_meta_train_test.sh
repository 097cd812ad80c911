#!/usr/bin/env bash
# Meta-training split over MPI ranks is the one-process run, bit for bit: the curve and every
# dataset of backbone.h5 (the backbone and all tasks' adapters) equal those of `apb meta-train`
# without mpirun, for 2 and 3 ranks (3 does not divide the 8 tasks evenly) and any thread count.
# What a multi-rank run cannot do is refused by name, on every rank, without hanging.
#   mpi_meta_train_test.sh PATH_TO_APB PATH_TO_MPIEXEC
set -euo pipefail
apb="$1"
mpirun=("$2" --oversubscribe --allow-run-as-root -np)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
cat > "$work/small.toml" <<TOML
[meta_train]
family = "point-reach"
steps = 600
start_steps = 200
eval_every = 200
eval_episodes = 2
[meta_train.td3]
hidden = [16, 16]
batch_size = 32
TOML
args=(meta-train --preset "$work/small.toml" --tasks 8 --seed 5)

"$apb" "${args[@]}" --threads 2 --checkpoint-every 0 --out "$work/one" > "$work/one.log" 2>&1 ||
  { cat "$work/one.log"; fail "the one-process run failed"; }
for np in 2 3; do
  "${mpirun[@]}" "$np" "$apb" "${args[@]}" --threads 1 --out "$work/np$np" > "$work/np$np.log" 2>&1 ||
    { cat "$work/np$np.log"; fail "the $np-rank run failed"; }
  grep -q "# $np MPI ranks" "$work/np$np.log" || fail "the $np-rank run did not run on $np ranks"
  cmp "$work/one/curve.csv" "$work/np$np/curve.csv" || {
    diff "$work/one/curve.csv" "$work/np$np/curve.csv" | head; fail "curves differ with $np ranks"; }
  /usr/bin/python3 "$(dirname "$0")/../tool/same_h5_datasets.py" "$work/one/backbone.h5" "$work/np$np/backbone.h5"
done

# refusals: they must name the problem and end every rank (timeout in ctest: never hang)
expect_refusal() {
  local want="$1"; shift
  if "$@" > "$work/refusal.log" 2>&1; then fail "accepted: $*"; fi
  grep -q -- "$want" "$work/refusal.log" || { cat "$work/refusal.log"; fail "no '$want' from: $*"; }
}
expect_refusal "9 ranks for 8 learners" "${mpirun[@]}" 9 "$apb" "${args[@]}" --threads 1 --out "$work/r1"
expect_refusal "write no checkpoints yet" "${mpirun[@]}" 2 "$apb" "${args[@]}" --checkpoint-every 200 \
  --out "$work/r2"
expect_refusal "only meta-train and pearl run over several MPI ranks" "${mpirun[@]}" 2 "$apb" td3 \
  --family point-reach --steps 100 --out "$work/r3"
echo "mpi_meta_train_test: passed"
