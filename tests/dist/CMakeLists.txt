apb_add_test(dist_tree_sum_test SOURCES tree_sum_test.cc LIBS apb_dist)

# Multi-rank checks, each a real mpirun on this machine (--oversubscribe: more ranks than
# cores; --allow-run-as-root: CI runs as root).
if(APB_WITH_MPI)
  add_executable(dist_mpi_check mpi_check_main.cc)
  target_link_libraries(dist_mpi_check PRIVATE apb_dist)
  set(apb_mpirun ${MPIEXEC_EXECUTABLE} --oversubscribe --allow-run-as-root ${MPIEXEC_NUMPROC_FLAG})
  foreach(np 1 2 3 5)
    add_test(NAME dist_mpi_tree_sum_np${np} COMMAND ${apb_mpirun} ${np} $<TARGET_FILE:dist_mpi_check> sum)
    set_tests_properties(dist_mpi_tree_sum_np${np} PROPERTIES TIMEOUT 120)
  endforeach()
  add_test(NAME dist_mpi_rank_failure COMMAND ${apb_mpirun} 3 $<TARGET_FILE:dist_mpi_check> fail)
  set_tests_properties(dist_mpi_rank_failure PROPERTIES TIMEOUT 120
    PASS_REGULAR_EXPRESSION "rank 2 of 3: deliberate failure")
endif()
# The commands over ranks against one process (tests/dist/mpi_<command>_test.sh)
if(APB_WITH_MPI)
  foreach(command meta_train pearl)
    add_test(NAME dist_mpi_${command}_test
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi_${command}_test.sh $<TARGET_FILE:apb>
                     ${MPIEXEC_EXECUTABLE})
    set_tests_properties(dist_mpi_${command}_test PROPERTIES TIMEOUT 300)
  endforeach()
endif()
