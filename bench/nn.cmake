# src/nn kernels: GFLOP/s of single products, layers, the project's networks and the planned
# baselines' shapes, each next to a large square GEMM in the same binary.
if(TARGET apb_nn)
  apb_add_bench(bench_nn SOURCES
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_kernels.cc ${CMAKE_CURRENT_SOURCE_DIR}/nn_products.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_baselines.cc ${CMAKE_CURRENT_SOURCE_DIR}/nn_sequence.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_attention.cc
    LIBS apb_nn)
endif()
