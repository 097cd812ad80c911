apb_add_test(common_atomic_file_test SOURCES atomic_file_test.cc LIBS apb_common)
apb_add_test(common_rng_test SOURCES rng_test.cc LIBS apb_common)
apb_add_test(common_rate_window_test SOURCES rate_window_test.cc LIBS apb_common)
apb_add_test(common_cpu_info_test SOURCES cpu_info_test.cc LIBS apb_common)
