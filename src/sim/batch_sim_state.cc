// BatchSim checkpoints: each environment's MuJoCo state field by field (never raw mjData
// memory: its header holds stack and buffer bookkeeping that an edited file could turn into
// heap corruption), its RNG and episode counters. Raw states of earlier apb checkpoints are
// still restored, converted field by field.
//
// What a resumed step reads, and so what is saved: the physics state mj_step integrates
// (time, qpos, qvel, act, ctrl, applied forces, mocap poses, userdata), the solver's warm
// start (qacc_warmstart), the warning counters BatchSim checks after a step, and the body
// positions xpos that the last substep's mj_forward left behind: mj_step computes positions
// before it integrates, so after a step xpos lags qpos by one substep, and rewards read it in
// BeforeStep (ant-dir, ant-goal). RestoreState validates every size against the model and
// every value for finiteness, writes the fields, runs mj_forward for consistent derived
// quantities, then writes the fields again (mj_forward overwrites the warm start and xpos)
// and the warning counters; the next mj_step recomputes all else from the state, so the run
// continues bit-identically in every family (tests/sim/batch_sim_state_test.cc).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <string>
#include <vector>

#include "common/error.h"
#include "sim/batch_sim.h"

namespace apb::sim {
namespace {

constexpr uint64_t kMagic = 0x31545353534A4D41ull;  // "AMJSSST1": apb MuJoCo state, v1
constexpr int kHeaderWords = 8;                     // magic and the 7 sizes below

// The per-environment layout: int64 header, float64 fields, int64 warning counters.
struct Layout {
  int64_t nq, nv, na, nu, nbody, nmocap, nuserdata;
  explicit Layout(const mjModel& m)
      : nq(m.nq), nv(m.nv), na(m.na), nu(m.nu), nbody(m.nbody), nmocap(m.nmocap),
        nuserdata(m.nuserdata) {}
  int64_t Doubles() const {
    return 1 + nq + 2 * nv + na + nu + nv + 6 * nbody + 7 * nmocap + nuserdata + 3 * nbody;
  }
  int64_t Bytes() const { return 8 * (kHeaderWords + Doubles() + 2 * mjNWARNING); }
};

// The saved fields in order: (pointer into mjData, count). Shared by save and restore, so
// the two cannot disagree.
template <class Data>
auto Fields(const Layout& l, Data& d) {
  using P = decltype(d.qpos);
  return std::array<std::pair<P, int64_t>, 11>{{{d.qpos, l.nq},
                                                {d.qvel, l.nv},
                                                {d.act, l.na},
                                                {d.ctrl, l.nu},
                                                {d.qacc_warmstart, l.nv},
                                                {d.xfrc_applied, 6 * l.nbody},
                                                {d.qfrc_applied, l.nv},
                                                {d.mocap_pos, 3 * l.nmocap},
                                                {d.mocap_quat, 4 * l.nmocap},
                                                {d.userdata, l.nuserdata},
                                                {d.xpos, 3 * l.nbody}}};
}

void SaveOne(const mjModel& m, const mjData& d, uint8_t* out) {
  const Layout l(m);
  const int64_t header[kHeaderWords] = {static_cast<int64_t>(kMagic), l.nq, l.nv, l.na,
                                        l.nu, l.nbody, l.nmocap, l.nuserdata};
  std::memcpy(out, header, sizeof header);
  out += sizeof header;
  std::memcpy(out, &d.time, 8);
  out += 8;
  for (const auto& [src, n] : Fields(l, d)) {
    std::memcpy(out, src, 8 * n);
    out += 8 * n;
  }
  for (int w = 0; w < mjNWARNING; ++w, out += 16) {
    const int64_t counts[2] = {d.warning[w].lastinfo, d.warning[w].number};
    std::memcpy(out, counts, 16);
  }
}

// Why `in` is not a state of this model, or "" if it is one.
std::string Invalid(const mjModel& m, const uint8_t* in) {
  const Layout l(m);
  int64_t header[kHeaderWords];
  std::memcpy(header, in, sizeof header);
  if (static_cast<uint64_t>(header[0]) != kMagic)
    return "not a field-wise MuJoCo state (a checkpoint of an earlier apb?)";
  const int64_t want[kHeaderWords - 1] = {l.nq, l.nv, l.na, l.nu, l.nbody, l.nmocap, l.nuserdata};
  if (!std::equal(want, want + kHeaderWords - 1, header + 1))
    return "sizes (nq, nv, na, nu, nbody, nmocap, nuserdata) differ from the model's";
  const uint8_t* values = in + sizeof header;
  for (int64_t i = 0; i < l.Doubles(); ++i) {
    double x;
    std::memcpy(&x, values + 8 * i, 8);
    if (!std::isfinite(x) || std::abs(x) > mjMAXVAL)
      return "value " + std::to_string(i) + " is " + std::to_string(x) + " (not a finite state)";
  }
  double time;
  std::memcpy(&time, values, 8);
  if (time < 0) return "negative simulation time";
  const uint8_t* warnings = values + 8 * l.Doubles();
  for (int w = 0; w < 2 * mjNWARNING; ++w) {
    int64_t c;
    std::memcpy(&c, warnings + 8 * w, 8);
    if (c < 0 || c > INT32_MAX) return "warning counters out of range";
  }
  return "";
}

// Writes the saved time and fields into d; returns the end of the fields in `in`.
const uint8_t* WriteFields(const Layout& l, const uint8_t* in, mjData* d) {
  std::memcpy(&d->time, in, 8);
  in += 8;
  for (const auto& [dst, n] : Fields(l, *d)) {
    std::memcpy(dst, in, 8 * n);
    in += 8 * n;
  }
  return in;
}

void RestoreOne(const mjModel& m, const uint8_t* in, mjData* d) {
  const Layout l(m);
  mj_resetData(&m, d);
  in += 8 * kHeaderWords;
  WriteFields(l, in, d);
  mj_forward(&m, d);  // derived quantities consistent with the state
  // mj_forward also overwrote what the last substep left and the next step reads: the solver
  // warm start (MuJoCo 2.2 stores its solution there) and xpos; so the fields again
  in = WriteFields(l, in, d);
  for (int w = 0; w < mjNWARNING; ++w, in += 16) {
    int64_t counts[2];
    std::memcpy(counts, in, 16);
    d->warning[w].lastinfo = static_cast<int>(counts[0]);
    d->warning[w].number = static_cast<int>(counts[1]);
  }
}

// Checkpoints of earlier apb versions hold each mjData's raw info header and main buffer. They
// are converted to the layout above, reading each field at the offset this process's mjData
// has for it (mj_makeData lays the buffer out from the model alone), so that they get the same
// checks and nothing is copied as memory.
constexpr size_t kRawBegin = offsetof(mjData, pstack);
constexpr size_t kRawHeaderBytes = offsetof(mjData, buffer) - kRawBegin;
int64_t RawBytes(const mjData& d) { return static_cast<int64_t>(kRawHeaderBytes) + d.nbuffer; }

std::vector<uint8_t> FromRaw(const mjModel& m, const mjData& d, const uint8_t* raw) {
  const Layout l(m);
  std::vector<uint8_t> out(l.Bytes());
  const int64_t header[kHeaderWords] = {static_cast<int64_t>(kMagic), l.nq, l.nv, l.na,
                                        l.nu, l.nbody, l.nmocap, l.nuserdata};
  uint8_t* o = out.data();
  std::memcpy(o, header, sizeof header);
  o += sizeof header;
  std::memcpy(o, raw + offsetof(mjData, time) - kRawBegin, 8);
  o += 8;
  const uint8_t* buffer = raw + kRawHeaderBytes;
  for (const auto& [field, n] : Fields(l, d)) {
    const ptrdiff_t at = reinterpret_cast<const uint8_t*>(field) - static_cast<const uint8_t*>(d.buffer);
    APB_CHECK(at >= 0 && at + 8 * n <= d.nbuffer);
    std::memcpy(o, buffer + at, 8 * n);
    o += 8 * n;
  }
  mjWarningStat warnings[mjNWARNING];
  std::memcpy(warnings, raw + offsetof(mjData, warning) - kRawBegin, sizeof warnings);
  for (const mjWarningStat& w : warnings) {
    const int64_t counts[2] = {w.lastinfo, w.number};
    std::memcpy(o, counts, 16);
    o += 16;
  }
  return out;
}

}  // namespace

BatchSimState BatchSim::SaveState() const {
  BatchSimState s;
  s.data_bytes = Layout(*env_model_[0]).Bytes();
  s.data.resize(static_cast<size_t>(s.data_bytes) * num_envs_);
  for (int i = 0; i < num_envs_; ++i) {
    if (Layout(*env_model_[i]).Bytes() != s.data_bytes)
      throw Error("BatchSim::SaveState(" + family_->Name() + "): environments differ in size");
    SaveOne(*env_model_[i], *data_[i], s.data.data() + static_cast<size_t>(i) * s.data_bytes);
  }
  s.rng = PackStates(rng_);
  s.episode_steps = episode_steps_;
  s.episode_sum = episode_sum_;
  s.obs = obs_;
  s.instability_resets = instability_resets_;
  return s;
}

void BatchSim::RestoreState(const BatchSimState& state) {
  const size_t n = static_cast<size_t>(num_envs_);
  BatchSimState converted;
  if (state.data_bytes == RawBytes(*data_[0]) && state.data.size() == n * state.data_bytes) {
    converted = state;  // a checkpoint of an earlier apb
    converted.data_bytes = Layout(*env_model_[0]).Bytes();
    converted.data.clear();
    for (size_t i = 0; i < n; ++i) {
      const std::vector<uint8_t> one =
          FromRaw(*env_model_[i], *data_[i], state.data.data() + i * state.data_bytes);
      converted.data.insert(converted.data.end(), one.begin(), one.end());
    }
  }
  const BatchSimState& s = converted.data.empty() ? state : converted;
  auto check = [&](bool ok, const std::string& what) {
    if (!ok) {
      throw Error("BatchSim::RestoreState(" + family_->Name() + ", " + std::to_string(n) +
                  " environments): " + what);
    }
  };
  const int64_t bytes = Layout(*env_model_[0]).Bytes();
  check(s.data_bytes == bytes, "the size of the MuJoCo state does not match this simulator "
                               "(another family?)");
  check(s.data.size() == n * s.data_bytes, "the MuJoCo state array does not match");
  check(s.rng.size() == 4 * n, "the RNG states do not match");
  check(s.episode_steps.size() == n && s.episode_sum.size() == n &&
            s.instability_resets.size() == n, "the episode counters do not match");
  check(s.obs.size() == obs_.size(), "the observations do not match");
  // validate everything before changing anything
  for (size_t i = 0; i < n; ++i) {
    const std::string why = Invalid(*env_model_[i], s.data.data() + i * bytes);
    check(why.empty(), "environment " + std::to_string(i) + ": " + why);
    check(s.episode_steps[i] >= 0 && s.episode_steps[i] < horizon_ && s.instability_resets[i] >= 0 &&
              std::isfinite(s.episode_sum[i]),
          "environment " + std::to_string(i) + ": episode counters out of range");
  }
  for (float x : s.obs) check(std::isfinite(x), "an observation is not finite");
  for (size_t i = 0; i < n; ++i) RestoreOne(*env_model_[i], s.data.data() + i * bytes, data_[i].get());
  UnpackStates(s.rng, rng_);
  episode_steps_ = s.episode_steps;
  episode_sum_ = s.episode_sum;
  obs_ = s.obs;
  instability_resets_ = s.instability_resets;
  std::fill(terminated_.begin(), terminated_.end(), 0);
  std::fill(truncated_.begin(), truncated_.end(), 0);
}

}  // namespace apb::sim
