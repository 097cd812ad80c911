apb_add_bench(pearl_bench CONTEXT_MAIN SOURCES ${CMAKE_CURRENT_LIST_DIR}/pearl_bench.cc LIBS apb_rl)
