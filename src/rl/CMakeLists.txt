add_library(apb_rl STATIC
  replay_buffer.cc
  action_noise.cc
  td3.cc
  td3_trainer.cc
  td3_trainer_checkpoint.cc
  task_slices.cc
  param_noise.cc
  adapter_reset.cc
  policy_file.cc
  adaptation.cc
  collect.cc
  behaviour_cloning.cc
)
target_link_libraries(apb_rl PUBLIC apb_common apb_nn apb_sim apb_storage TBB::tbb)
