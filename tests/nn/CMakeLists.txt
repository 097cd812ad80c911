# One test binary per src/nn file; helpers in test_util.h.
foreach(t activation adam affine apb_policy checkpoint gemm gemm_kernels init mlp no_alloc params
          stacked_affine twin_critic)
  apb_add_test(nn_${t}_test SOURCES ${t}_test.cc LIBS apb_nn)
endforeach()
