if(APB_WITH_MPI)
  add_executable(dist_tree_sum_bench ${CMAKE_CURRENT_LIST_DIR}/dist_tree_sum_bench.cc)
  target_link_libraries(dist_tree_sum_bench PRIVATE apb_dist)
endif()
