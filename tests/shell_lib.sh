# What the shell tests share. Source it after setting `work` (the test's temporary directory):
#   source "$(dirname "$0")/../shell_lib.sh"
fail() { echo "FAIL: $*"; exit 1; }

# expect_refusal MESSAGE COMMAND...: COMMAND must end with exit status 1 (an error: not a
# crash, a signal, or a hang past 120 s; a run over MPI ranks must end every rank) and say
# MESSAGE (fixed text).
expect_refusal() {
  local message="$1" rc=0; shift
  timeout 120 "$@" > "$work/refusal.log" 2>&1 || rc=$?
  [[ $rc != 0 ]] || fail "accepted: $*"
  [[ $rc == 1 ]] || { cat "$work/refusal.log"; fail "exit status $rc (expected 1) from: $*"; }
  grep -qF -- "$message" "$work/refusal.log" || { cat "$work/refusal.log"; fail "no '$message' from: $*"; }
}

# kill_once_exists FILE LOG COMMAND...: COMMAND in the background (output to LOG), SIGKILLed as
# soon as FILE exists; fails if it wrote none within 30 s.
kill_once_exists() {
  local file="$1" log="$2"; shift 2
  "$@" > "$log" 2>&1 &
  local pid=$!
  for _ in $(seq 3000); do
    [[ -f "$file" ]] && break
    sleep 0.01
  done
  kill -KILL "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  [[ -f "$file" ]] || { cat "$log"; fail "no $file was written"; }
}

# start_and_kill DIR: the caller's run ("$apb" "${args[@]}" --threads 2) with --out DIR in the
# background, SIGKILLed as soon as DIR/checkpoint.h5 exists. Fails if it wrote none, or if it
# had already finished (its curve.csv is that of the uninterrupted run in $work/full): then
# the resume that follows would test nothing.
start_and_kill() {
  kill_once_exists "$1/checkpoint.h5" "$1.log" "$apb" "${args[@]}" --threads 2 --out "$1"
  if cmp -s "$work/full/curve.csv" "$1/curve.csv"; then
    fail "the run finished before it could be killed; nothing was tested"
  fi
}
