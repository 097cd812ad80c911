add_library(apb_rl STATIC
  # shared machinery
  replay_buffer.cc
  action_noise.cc
  param_noise.cc
  adapter_reset.cc
  task_slices.cc
  evaluation.cc
  returns.cc
  rollout_store.cc
  trajectory_buffer.cc
  sim_state_file.cc
  off_policy_loop.cc
  off_policy_loop_checkpoint.cc
  rank_checkpoint.cc
  on_policy_loop.cc
  run_schedule.cc
  test_episodes_file.cc
  offline_loop.cc
  policy_file.cc
  adaptation.cc
  collect.cc
  collect_actor.cc
  behaviour_cloning.cc
  # one file pair per algorithm
  algos/td3.cc
  algos/td3_learner.cc
  algos/sac.cc
  algos/sac_parts.cc
  algos/meta_dt_data.cc
  algos/pearl.cc
  algos/pearl_loop.cc
  algos/pearl_loop_checkpoint.cc
  algos/vpg.cc
  algos/bc.cc
  algos/ppo.cc
  algos/varibad_buffer.cc
  algos/varibad_encoder.cc
  algos/varibad_decoder.cc
  algos/varibad_vae.cc
  algos/varibad_norm.cc
  algos/varibad.cc
  linear_baseline.cc
  trpo.cc
  algos/maml_policy.cc
  algos/maml_inner.cc
  algos/maml.cc
  algos/maml_outer.cc
  algos/maml_adapt.cc
  # Meta-DT (offline, on per-task datasets)
  dt_segments.cc
  algos/meta_dt_world_model.cc
  algos/meta_dt.cc
  algos/meta_dt_rollout.cc
  loss_curve_loop.cc
)
target_link_libraries(apb_rl PUBLIC apb_common apb_nn apb_sim apb_storage TBB::tbb)
