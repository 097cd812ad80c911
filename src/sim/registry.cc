#include "sim/registry.h"

#include <memory>

#include "common/error.h"
#include "sim/model.h"
#include "sim/tasks/families.h"

namespace apb::sim {
namespace {

const std::vector<std::unique_ptr<TaskFamily>>& Registry() {
  static const std::vector<std::unique_ptr<TaskFamily>> registry = [] {
    std::vector<std::unique_ptr<TaskFamily>> r;
    r.push_back(MakeCheetahVel());
    r.push_back(MakeCheetahDir());
    r.push_back(MakeAntGoal());
    r.push_back(MakeAntDir());
    r.push_back(MakeHopperRandParams());
    r.push_back(MakeWalkerRandParams());
    r.push_back(MakeHalfCheetah());
    r.push_back(MakePointReach());
    return r;
  }();
  return registry;
}

}  // namespace

std::vector<std::string> FamilyNames() {
  std::vector<std::string> names;
  for (const auto& f : Registry()) names.push_back(f->Name());
  return names;
}

const TaskFamily& GetFamily(const std::string& name) {
  for (const auto& f : Registry())
    if (f->Name() == name) return *f;
  std::string valid;
  for (const auto& n : FamilyNames()) valid += (valid.empty() ? "" : ", ") + n;
  throw Error("unknown task family '" + name + "'; valid families: " + valid);
}

std::pair<int, int> FamilyDims(const std::string& name) {
  const TaskFamily& family = GetFamily(name);
  const ModelPtr model = LoadBundledModel(family.ModelName());
  return {family.ObsDim(*model), model->nu};
}

}  // namespace apb::sim
