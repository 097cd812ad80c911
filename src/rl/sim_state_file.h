// A BatchSim's checkpoint state (sim::BatchSimState) in a group of an HDF5 file:
//   <group>/{data,rng,episode_steps,episode_sum,obs,instability_resets}
#pragma once

#include <string>

#include "sim/batch_sim.h"

namespace apb::h5 {
class File;
}

namespace apb::rl {

// envs_are_learners: the environments belong to the learners, learner-major (marked as learner
// rows, storage/learner_blocks.h); otherwise they are rank 0's (PEARL's collection and test
// environments, whose state no later data depend on, or only rank 0 uses).
void WriteSimState(h5::File& f, const std::string& group, const sim::BatchSimState& s,
                   bool envs_are_learners = true);
// Shapes come from the simulator that will receive the state; the per-environment size of the
// MuJoCo state from the file (BatchSim::RestoreState checks it against the simulator's).
sim::BatchSimState ReadSimState(const h5::File& f, const std::string& group,
                                const sim::BatchSim& into);

}  // namespace apb::rl
