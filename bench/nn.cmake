# src/nn kernels: GFLOP/s of forward+backward next to a large square GEMM in the same binary.
if(TARGET apb_nn)
  apb_add_bench(bench_nn SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/nn_kernels.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_products.cc LIBS apb_nn)
endif()
