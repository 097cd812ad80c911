# One test binary per src/nn file; helpers in test_util.h.
foreach(t activation adam affine apb_policy checkpoint flat_ops gemm grad_clip init lr_schedule
          mlp no_alloc params sgd stacked_affine twin_critic)
  apb_add_test(nn_${t}_test SOURCES ${t}_test.cc LIBS apb_nn)
endforeach()
