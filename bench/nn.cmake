# src/nn kernels: GFLOP/s of single products, layers, the project's networks and the planned
# baselines' shapes, each next to a large square GEMM in the same binary.
if(TARGET apb_nn)
  apb_add_bench(bench_nn CONTEXT_MAIN SOURCES
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_kernels.cc ${CMAKE_CURRENT_SOURCE_DIR}/nn_products.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_baselines.cc ${CMAKE_CURRENT_SOURCE_DIR}/nn_sequence.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_attention.cc
    ${CMAKE_CURRENT_SOURCE_DIR}/nn_decision_transformer.cc
    LIBS apb_nn)
endif()

# The candidate libraries of issue 14 measured beside nn::Gemm (bench/gemm_candidates.cc),
# only where Debian's libblis-dev and libxsmm-dev happen to be installed.
find_path(APB_BLIS_INCLUDE blis.h PATH_SUFFIXES x86_64-linux-gnu/blis-openmp)
find_library(APB_BLIS_LIBRARY blis PATH_SUFFIXES x86_64-linux-gnu/blis-openmp)
find_path(APB_XSMM_INCLUDE libxsmm.h)
find_library(APB_XSMM_LIBRARY xsmm)
find_library(APB_XSMM_NOBLAS xsmmnoblas)
if(TARGET apb_nn AND APB_BLIS_INCLUDE AND APB_BLIS_LIBRARY AND APB_XSMM_INCLUDE
   AND APB_XSMM_LIBRARY AND APB_XSMM_NOBLAS)
  apb_add_bench(bench_gemm_candidates SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/gemm_candidates.cc
    LIBS apb_nn ${APB_BLIS_LIBRARY} ${APB_XSMM_LIBRARY} ${APB_XSMM_NOBLAS} pthread rt dl m)
  target_include_directories(bench_gemm_candidates SYSTEM PRIVATE ${APB_BLIS_INCLUDE}
    ${APB_XSMM_INCLUDE})
endif()
