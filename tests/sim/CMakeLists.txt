apb_add_test(sim_test
  SOURCES model_test.cc registry_test.cc task_rewards_test.cc rand_params_test.cc
          batch_sim_test.cc batch_sim_state_test.cc
  LIBS apb_sim)
