apb_add_test(rl_test SOURCES replay_buffer_test.cc evaluation_test.cc returns_test.cc on_policy_test.cc action_noise_test.cc td3_test.cc sac_test.cc exploration_test.cc policy_file_test.cc adaptation_test.cc checkpoint_test.cc LIBS apb_rl)
apb_add_test(rl_collect_test SOURCES collect_test.cc LIBS apb_rl)
apb_add_test(rl_bc_test SOURCES bc_test.cc offline_test.cc LIBS apb_rl)
apb_add_test(rl_maml_test SOURCES maml_math_test.cc maml_test.cc LIBS apb_rl)
