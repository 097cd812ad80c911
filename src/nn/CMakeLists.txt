add_library(apb_nn STATIC
  activation.cc
  adam.cc
  affine.cc
  apb_policy.cc
  concat.cc
  context_encoder.cc
  diag_gaussian.cc
  flat_ops.cc
  gaussian_head.cc
  gaussian_kl.cc
  gemm.cc
  gemm_avx2.cc
  gemm_avx512.cc
  gru.cc
  grad_clip.cc
  init.cc
  log_std_param.cc
  lr_schedule.cc
  mlp.cc
  params.cc
  product_of_gaussians.cc
  sgd.cc
  stacked_affine.cc
  tanh_gaussian.cc
  twin_critic.cc
  # the transformer of Meta-DT
  attention.cc
  decision_transformer.cc
  dropout.cc
  dt_train_step.cc
  embedding.cc
  layer_norm.cc
  transformer.cc
  transformer_block.cc
)
target_link_libraries(apb_nn PUBLIC apb_common apb_dist Eigen3::Eigen TBB::tbb)
target_compile_options(apb_nn PRIVATE -Wno-maybe-uninitialized)  # false positives in GCC 12 AVX-512 intrinsics under Eigen
