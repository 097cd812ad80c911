add_library(apb_nn STATIC
  activation.cc
  adam.cc
  affine.cc
  apb_policy.cc
  checkpoint.cc
  gemm.cc
  gemm_avx2.cc
  gemm_avx512.cc
  init.cc
  mlp.cc
  params.cc
  stacked_affine.cc
  twin_critic.cc
)
target_link_libraries(apb_nn PUBLIC apb_common apb_storage Eigen3::Eigen TBB::tbb)
target_compile_options(apb_nn PRIVATE -Wno-maybe-uninitialized)  # false positives in GCC 12 AVX-512 intrinsics under Eigen
