#include "rl/run_schedule.h"

#include <chrono>
#include <optional>

#include <oneapi/tbb/global_control.h>

namespace apb::rl {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Whether advancing from `before` to `after` reached a multiple of `every` (0: never).
bool Crossed(int64_t before, int64_t after, int64_t every) {
  return every > 0 && after / every > before / every;
}

}  // namespace

double RunOnSchedule(const RunSchedule& s, const RunHooks& h) {
  std::optional<tbb::global_control> thread_limit;
  if (s.num_threads > 0)
    thread_limit.emplace(tbb::global_control::max_allowed_parallelism, s.num_threads);
  const auto t0 = Clock::now();
  auto last_report = t0;
  double eval_seconds = 0.0;
  auto evaluate = [&] {
    if (!h.evaluate) return;
    const auto start = Clock::now();
    h.evaluate();
    eval_seconds += Seconds(start);
  };
  const int64_t start = h.position();
  if (h.evaluate_first) evaluate();
  while (h.position() < s.budget) {
    const int64_t before = h.position();
    h.advance();
    const int64_t now = h.position();
    if (Crossed(before, now, s.eval_every) || now == s.budget) evaluate();
    if (Crossed(before, now, s.checkpoint_every) && h.checkpoint) h.checkpoint();
    if (Seconds(last_report) >= s.progress_seconds) {
      last_report = Clock::now();
      h.report(Seconds(t0));
    }
  }
  const int64_t end = h.position();
  if (s.checkpoint_every > 0 && end > start && end % s.checkpoint_every != 0 && h.checkpoint)
    h.checkpoint();
  h.report(Seconds(t0));
  return eval_seconds;
}

}  // namespace apb::rl
