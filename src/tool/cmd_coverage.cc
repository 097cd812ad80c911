// apb coverage: the Theorem 2 report (apb.md §9). Ḡ = {g_i(s)}: the meta-training tasks'
// input maps applied to states from their replay buffers (META/backbone.h5 and
// META/replay_states.h5); X_t = {g_t(s)}: the adapted task's map on its own replay states
// (ADAPTED/policy.h5 and ADAPTED/replay_states.h5). Prints |X_OOD|, ε_max, the Lipschitz bound
// of the backbone, ‖h_t‖_op and the bound; writes ADAPTED/coverage.csv and a histogram PNG.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>

#include "common/error.h"
#include "rl/policy_file.h"
#include "storage/curve_file.h"
#include "storage/state_sample.h"
#include "theory/coverage.h"
#include "tool/commands.h"
#include "tool/python_script.h"

namespace apb::tool {
namespace {

struct CoverageFlags {
  std::string meta_dir, adapted_dir, python = kDefaultPython;
  double threshold = 0.1;
  int learner = 0;
  bool no_plot = false;
};

// g_task(s) for every state of `states`' block `block`, appended to `out` (rows x obs_dim).
void ApplyInputMap(nn::ApbPolicy& policy, int task, const storage::StateSample& states,
                   int64_t block, std::vector<double>* out) {
  const nn::StackedAffine& g = policy.g();
  const int64_t ds = g.in_dim();
  if (states.obs_dim != ds)
    throw Error("coverage: replay states have obs_dim " + std::to_string(states.obs_dim) +
                " but the policy expects " + std::to_string(ds));
  for (int64_t i = 0; i < states.per_task; ++i) {
    const float* s = states.Row(block, i);
    for (int64_t r = 0; r < ds; ++r) {
      double v = g.Bias(task)[r];
      for (int64_t c = 0; c < ds; ++c) v += static_cast<double>(g.Weight(task)[r * ds + c]) * s[c];
      out->push_back(v);
    }
  }
}

// Theorem 2 bounds the adaptation of g_t, h_t on the meta-trained backbone: an adapted run
// whose learner carries any other backbone (--scratch, --random-backbone, another meta-train
// run) is refused.
void RequireSameBackbone(const CoverageFlags& f, nn::ApbPolicy& meta,
                         nn::ApbPolicy& adapted) {  // only read (nn has no const f())
  nn::Mlp& a = meta.f();
  nn::Mlp& b = adapted.f();
  const int k = b.num_tasks() == 1 ? 0 : f.learner;
  bool same = a.dims() == b.dims();
  for (int l = 0; same && l < a.num_layers(); ++l) {
    const nn::StackedAffine& x = a.layer(l);
    const nn::StackedAffine& y = b.layer(l);
    same = std::equal(x.Weight(0), x.Weight(0) + x.in_dim() * x.out_dim(), y.Weight(k)) &&
           std::equal(x.Bias(0), x.Bias(0) + x.out_dim(), y.Bias(k));
  }
  if (!same)
    throw Error("coverage: learner " + std::to_string(f.learner) + " of " + f.adapted_dir +
                "/policy.h5 was not adapted on the backbone of " + f.meta_dir +
                "/backbone.h5 (another meta-train run, --scratch or --random-backbone)");
}

theory::PointSet ToPoints(const std::vector<double>& flat, int64_t dim) {
  theory::PointSet p(static_cast<int64_t>(flat.size()) / dim, dim);
  std::copy(flat.begin(), flat.end(), p.data());
  return p;
}

theory::CoverageInputs BuildInputs(const CoverageFlags& f) {
  const rl::LoadedPolicy meta = rl::LoadPolicy(f.meta_dir + "/backbone.h5");
  const rl::LoadedPolicy adapted = rl::LoadPolicy(f.adapted_dir + "/policy.h5");
  const storage::StateSample meta_states = storage::ReadStateSample(f.meta_dir + "/replay_states.h5");
  const storage::StateSample test_states =
      storage::ReadStateSample(f.adapted_dir + "/replay_states.h5");
  if (!meta.info.config.shared_backbone)
    throw Error("coverage: " + f.meta_dir + "/backbone.h5 has no shared backbone (not from meta-train)");
  const int tasks = meta.info.config.num_tasks;
  if (meta_states.num_tasks != tasks)
    throw Error("coverage: " + f.meta_dir + "/replay_states.h5 has " +
                std::to_string(meta_states.num_tasks) + " tasks, the backbone " + std::to_string(tasks));
  if (f.learner < 0 || f.learner >= adapted.info.config.num_tasks || f.learner >= test_states.num_tasks)
    throw Error("--learner " + std::to_string(f.learner) + " is not in " + f.adapted_dir);
  RequireSameBackbone(f, *meta.policy, *adapted.policy);
  const int64_t ds = meta.info.config.obs_dim;
  std::vector<double> train, test;
  for (int k = 0; k < tasks; ++k) ApplyInputMap(*meta.policy, k, meta_states, k, &train);
  ApplyInputMap(*adapted.policy, f.learner, test_states, f.learner, &test);
  theory::CoverageInputs in;
  in.train_points = ToPoints(train, ds);
  in.test_points = ToPoints(test, ds);
  in.threshold = f.threshold;
  nn::Mlp& backbone = meta.policy->f();
  for (int l = 0; l < backbone.num_layers(); ++l) {
    const nn::StackedAffine& layer = backbone.layer(l);
    Eigen::MatrixXd w(layer.out_dim(), layer.in_dim());
    for (int64_t r = 0; r < layer.out_dim(); ++r)
      for (int64_t c = 0; c < layer.in_dim(); ++c) w(r, c) = layer.Weight(0)[r * layer.in_dim() + c];
    in.layers.push_back(w);
  }
  const nn::StackedAffine& h = adapted.policy->h();
  in.h_weight.resize(h.out_dim(), h.in_dim());
  for (int64_t r = 0; r < h.out_dim(); ++r)
    for (int64_t c = 0; c < h.in_dim(); ++c)
      in.h_weight(r, c) = h.Weight(f.learner)[r * h.in_dim() + c];
  return in;
}

void Run(const CoverageFlags& f) {
  const theory::CoverageInputs in = BuildInputs(f);
  const theory::CoverageResult r = theory::ComputeCoverage(in);
  std::printf("Theorem 2 coverage report (apb.md §9)\n");
  std::printf("  meta-training inputs |G|        %lld (from %s)\n",
              static_cast<long long>(in.train_points.rows()), f.meta_dir.c_str());
  std::printf("  test inputs |X_t|               %lld (from %s, learner %d)\n",
              static_cast<long long>(in.test_points.rows()), f.adapted_dir.c_str(), f.learner);
  std::printf("  distance threshold              %g\n", f.threshold);
  std::printf("  |X_OOD|                         %d\n", r.num_ood);
  std::printf("  eps_max                         %.6g\n", r.eps_max);
  std::printf("  Lipschitz bound L (prod ||W||2) %.6g\n", r.lipschitz);
  std::printf("  ||h_t||_op                      %.6g\n", r.h_op_norm);
  std::printf("  bound 2 L ||h_t|| |X_OOD| eps   %.6g\n", r.bound);
  const std::string csv = f.adapted_dir + "/coverage.csv";
  std::ostringstream out;
  out << "distance,ood\n";
  for (double d : r.distances) out << d << ',' << (d > f.threshold ? 1 : 0) << '\n';
  storage::WriteTextFileAtomically(csv, out.str());
  if (f.no_plot) return;
  const std::string png = f.adapted_dir + "/coverage.png";
  RunPythonScript(f.python, ScriptPath("plot_coverage.py"),
                  {csv, png, std::to_string(f.threshold)});
  std::printf("wrote %s and %s\n", csv.c_str(), png.c_str());
}

}  // namespace

void RegisterCoverage(CLI::App& app) {
  auto f = std::make_shared<CoverageFlags>();
  CLI::App* cmd = app.add_subcommand("coverage", "Theorem 2 report: OOD inputs of an adapted task");
  cmd->add_option("--backbone", f->meta_dir, "run directory of apb meta-train")->required();
  cmd->add_option("--adapted", f->adapted_dir, "run directory of apb adapt")->required();
  cmd->add_option("--threshold", f->threshold, "distance beyond which an input is OOD")
      ->capture_default_str();
  cmd->add_option("--learner", f->learner, "which seed of the adapted run")->capture_default_str();
  cmd->add_option("--python", f->python, "Python with matplotlib")->capture_default_str();
  cmd->add_flag("--no-plot", f->no_plot, "skip the histogram");
  cmd->callback([f] {
    if (!(f->threshold >= 0) || !std::isfinite(f->threshold))
      throw Error("coverage: --threshold must be finite and >= 0");
    if (f->learner < 0) throw Error("coverage: --learner must be >= 0");
    Run(*f);
  });
}

}  // namespace apb::tool
