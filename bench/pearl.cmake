apb_add_bench(pearl_bench SOURCES ${CMAKE_CURRENT_LIST_DIR}/pearl_bench.cc LIBS apb_rl)
