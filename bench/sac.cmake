apb_add_bench(sac_bench CONTEXT_MAIN SOURCES ${CMAKE_CURRENT_LIST_DIR}/sac_bench.cc LIBS apb_rl)
