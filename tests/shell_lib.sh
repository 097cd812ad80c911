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

# tiny_maml_preset VARIANT STEPS: an apb maml preset of seconds on point-reach for VARIANT's
# section: 3 tasks of 4 trajectories, STEPS per environment, a 32-32 policy (CAVIA: 3 context
# parameters), 2 test-time steps of 3 trajectories on two test tasks.
tiny_maml_preset() {
  cat <<TOML
[$1]
family = "point-reach"
meta_batch = 3
envs_per_learner = 4
rollout_steps = 50
resample_tasks = true
never_terminate = true
steps = $2
eval_every = 500
eval_episodes = 2
[$1.learner]
hidden = [32, 32]
context_dim = 3
[$1.test]
params = [0.5, 2.0]
steps = 2
trajectories = 3
TOML
}

# small_pearl_preset ITERATIONS: an apb pearl preset of seconds on point-reach: 2 training
# tasks, 32-wide networks, evaluations every 2 iterations of 3 episodes on two test tasks.
small_pearl_preset() {
  cat <<TOML
family = "point-reach"
params = [0.5, 2.5]
test_params = [1.5, 0.2]
iterations = $1
initial_steps = 100
tasks_per_iteration = 2
prior_steps = 50
extra_posterior_steps = 50
train_steps = 100
buffer_size = 5000
eval_every = 2
eval_episodes = 3
[pearl]
encoder_hidden = [32, 32]
policy_hidden = [32, 32]
meta_batch = 2
embedding_batch = 20
[sac]
hidden = [32, 32]
batch_size = 32
TOML
}
