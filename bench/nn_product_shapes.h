// The products the TD3/APB networks run (obs 17, act 6, 256-256 layers, a batch of `rows`),
// each with its caller's transpositions (affine.cc: forward X W^T = NT, input gradient
// dY W = NN, weight gradient dY^T X = TN). Shared by bench_nn and bench_gemm_candidates.
#pragma once

#include <cstdint>

#include "nn/gemm.h"

namespace apb::nn::bench {

struct Product {
  const char* name;
  Trans ta, tb;
  int64_t m, n, k;  // 0 stands for the batch's row count
};

inline constexpr Trans N = Trans::kNo, T = Trans::kYes;
inline constexpr Product kProducts[] = {
    {"wide_fwd_256x256", N, T, 0, 256, 256},  // a 256 -> 256 layer, for reference
    {"wide_dw_256x256", T, N, 256, 256, 0},
    {"act_fwd_n6", N, T, 0, 6, 256},  // action layer 256 -> 6
    {"act_dw_m6", T, N, 6, 256, 0},
    {"act_dx_k6", N, N, 0, 256, 6},
    {"q_fwd_n1", N, T, 0, 1, 256},  // Q head 256 -> 1
    {"q_dw_m1", T, N, 1, 256, 0},
    {"q_dx_k1", N, N, 0, 256, 1},
    {"critic_in_fwd_k23", N, T, 0, 256, 23},  // critic input layer 23 -> 256
    {"critic_in_dw_n23", T, N, 256, 23, 0},
    {"critic_in_dx_n23", N, N, 0, 23, 256},
    {"actor_in_dw_n17", T, N, 256, 17, 0},  // backbone input layer 17 -> 256
    {"actor_in_dx_n17", N, N, 0, 17, 256},
    {"adapter17_fwd", N, T, 0, 17, 17},  // adapter g 17 -> 17
    {"adapter17_dx", N, N, 0, 17, 17},
    {"adapter17_dw", T, N, 17, 17, 0},
    {"adapter6_fwd", N, T, 0, 6, 6},  // adapter h 6 -> 6
    {"adapter6_dw", T, N, 6, 6, 0},
};

// m, n, k of a product for a batch of `rows`.
inline void ProductShape(const Product& p, int64_t rows, int64_t& m, int64_t& n, int64_t& k) {
  m = p.m ? p.m : rows;
  n = p.n ? p.n : rows;
  k = p.k ? p.k : rows;
}

}  // namespace apb::nn::bench
