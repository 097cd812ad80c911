# Processes of one run (MPI when found; docs/distributed.md). Without MPI the build and every
# single-process result are unchanged.
add_library(apb_dist STATIC tree_sum.cc local_communicator.cc)
target_link_libraries(apb_dist PUBLIC apb_common TBB::tbb)
if(APB_WITH_MPI)
  target_sources(apb_dist PRIVATE mpi_communicator.cc)
  target_link_libraries(apb_dist PUBLIC MPI::MPI_CXX)
  target_compile_definitions(apb_dist PUBLIC APB_WITH_MPI)
endif()
