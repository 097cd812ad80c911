add_library(apb_sim STATIC
  model.cc
  task_family.cc
  rand_params.cc
  registry.cc
  batch_sim.cc
  batch_sim_state.cc
  throughput.cc
  tasks/task_util.cc
  tasks/cheetah_common.cc
  tasks/cheetah_vel.cc
  tasks/cheetah_dir.cc
  tasks/halfcheetah.cc
  tasks/ant_common.cc
  tasks/ant_goal.cc
  tasks/ant_dir.cc
  tasks/rand_params_common.cc
  tasks/hopper_rand_params.cc
  tasks/walker_rand_params.cc
  tasks/point_reach.cc
)
target_link_libraries(apb_sim PUBLIC apb_common apb_mujoco TBB::tbb)
