apb_add_bench(td3_bench CONTEXT_MAIN SOURCES ${CMAKE_CURRENT_LIST_DIR}/td3_bench.cc LIBS apb_rl)
