// The processes of this apb invocation (dist/communicator.h): one, or the ranks of an mpirun
// job. main sets it first thing; until then (and in tests) it is the one-process communicator.
#pragma once

#include <memory>

#include "dist/communicator.h"

namespace apb::tool {

dist::Communicator& World();
void SetWorld(std::unique_ptr<dist::Communicator> comm);

}  // namespace apb::tool
