# One test binary per src/nn file; helpers in test_util.h.
foreach(t activation adam affine apb_policy concat diag_gaussian flat_ops gaussian_head
          gaussian_kl gemm gemm_kernels grad_clip init log_std_param lr_schedule mlp no_alloc params sgd
          stacked_affine tanh_gaussian twin_critic)
  apb_add_test(nn_${t}_test SOURCES ${t}_test.cc LIBS apb_nn)
endforeach()
apb_add_test(nn_gru_test SOURCES gru_test.cc LIBS apb_nn)
apb_add_test(nn_context_encoder_test SOURCES context_encoder_test.cc LIBS apb_nn)
# the transformer of Meta-DT
foreach(t attention decision_transformer dropout embedding layer_norm transformer
          transformer_block)
  apb_add_test(nn_${t}_test SOURCES ${t}_test.cc LIBS apb_nn)
endforeach()
