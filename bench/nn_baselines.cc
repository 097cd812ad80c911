// GFLOP/s of the networks the planned baselines run (GEMM flops only), next to the large GEMM
// of the same binary (BM_LargeGemmTiled). Arguments: rows, threads.
//  - MAML: its 64-64 tanh policy (obs 17 -> 64 -> 64 -> act 6) over 800 rows: the rollouts'
//    forward pass, and forward + backward (the inner-loop policy gradient).
//  - PEARL: 3 x 300 networks shared by 16 tasks x 256 rows (one GEMM per layer over all rows):
//    the Q network (obs 17 + act 6 + latent 5) -> 300 -> 300 -> 300 -> 1 with weight
//    gradients, and the policy (obs + latent) -> 300 -> 300 -> 300 -> 12 (mean, log std) with
//    weight and input gradients.
// GRU and attention shapes: nn_sequence.cc.
#include <benchmark/benchmark.h>

#include "nn_bench.h"

namespace apb::nn::bench {
namespace {

const MlpShape kMamlPolicy{1, {17, 64, 64, 6}, Activation::kTanh, Activation::kNone};
const MlpShape kPearlQ{1, {28, 300, 300, 300, 1}, Activation::kRelu, Activation::kNone};
const MlpShape kPearlPolicy{1, {22, 300, 300, 300, 12}, Activation::kRelu, Activation::kNone};

void BM_MamlPolicyForward(benchmark::State& state) {
  RunMlp(state, kMamlPolicy, state.range(0), MlpPass::kForward);
}
void BM_MamlPolicyTrain(benchmark::State& state) {
  RunMlp(state, kMamlPolicy, state.range(0), MlpPass::kWeightGrads);
}
void BM_PearlQ(benchmark::State& state) {
  RunMlp(state, kPearlQ, state.range(0), MlpPass::kWeightGrads);
}
void BM_PearlPolicy(benchmark::State& state) {
  RunMlp(state, kPearlPolicy, state.range(0), MlpPass::kAllGrads);
}

BENCHMARK(BM_MamlPolicyForward)
    ->ArgsProduct({{800}, {1, 2}})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_MamlPolicyTrain)
    ->ArgsProduct({{800}, {1, 2}})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_PearlQ)
    ->ArgsProduct({{16 * 256}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_PearlPolicy)
    ->ArgsProduct({{16 * 256}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace apb::nn::bench
