// The explicit registry of task families, in a fixed order.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "sim/task_family.h"

namespace apb::sim {

// Every registered family name, in registry order.
std::vector<std::string> FamilyNames();

// The family called `name`; throws apb::Error listing the valid names if there is none.
const TaskFamily& GetFamily(const std::string& name);

// (observation width, action width) of the family called `name` (loads its bundled model).
std::pair<int, int> FamilyDims(const std::string& name);

}  // namespace apb::sim
