#include "tool/world.h"

namespace apb::tool {
namespace {

std::unique_ptr<dist::Communicator>& Slot() {
  static std::unique_ptr<dist::Communicator> comm = dist::MakeLocalCommunicator();
  return comm;
}

}  // namespace

dist::Communicator& World() { return *Slot(); }

void SetWorld(std::unique_ptr<dist::Communicator> comm) { Slot() = std::move(comm); }

}  // namespace apb::tool
