// The pair decoder against its Mlp run on the pairs' concatenated inputs [z, x]: the outputs,
// every weight gradient and the latents' gradients (the sums of the input gradients' z columns
// over each latent's pairs); the same bits on one and two threads; shapes refused by name.
#include "rl/algos/varibad_decoder.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "common/expect_error.h"
#include "../nn/test_util.h"

namespace apb::rl {
namespace {

constexpr int64_t kLatent = 3, kX = 5, kLatents = 7, kPerLatent = 40, kSteps = 11;

struct Case {
  nn::RowMatrix z, x, c;  // c: d_out, the loss sum(c ⊙ out)
  std::vector<int64_t> step;
};

Case MakeCase(int64_t out, Rng& rng, int64_t latents = kLatents, int64_t per_latent = kPerLatent) {
  Case k{nn::testing::RandomMatrix(latents, kLatent, rng),
         nn::testing::RandomMatrix(kSteps, kX, rng),
         nn::testing::RandomMatrix(latents * per_latent, out, rng), {}};
  for (int64_t i = 0; i < latents * per_latent; ++i) k.step.push_back(rng.Below(kSteps));
  return k;
}

void ExpectLikeTheMlp(const std::vector<int64_t>& hidden, int64_t out) {
  nn::ParamSet params;
  PairDecoder dec(params, "decoder", kLatent, kX, hidden, out, params.AddGroup("decoder"));
  params.Allocate();
  Rng rng(4);
  dec.mlp().InitFanInUniform(0, rng);
  const Case k = MakeCase(out, rng);
  const int64_t pairs = kLatents * kPerLatent;

  const nn::ConstMatrixView y = dec.Forward(nn::View(k.z), nn::View(k.x), k.step, kPerLatent);
  const std::vector<float> pair_out(y.data, y.data + pairs * out);
  nn::RowMatrix d_z(kLatents, kLatent);
  params.ZeroGrad();
  dec.Backward(nn::View(k.c), nn::View(d_z));
  const std::vector<float> pair_grads(params.grads().begin(), params.grads().end());

  nn::RowMatrix in(pairs, kLatent + kX), d_in(pairs, kLatent + kX);
  for (int64_t i = 0; i < pairs; ++i) {
    in.row(i).head(kLatent) = k.z.row(i / kPerLatent);
    in.row(i).tail(kX) = k.x.row(k.step[i]);
  }
  nn::MlpCache cache = dec.mlp().MakeCache(pairs);
  dec.mlp().Forward(nn::View(in), pairs, cache);
  const nn::ConstMatrixView ref = dec.mlp().Output(cache, pairs);
  for (int64_t i = 0; i < pairs * out; ++i)
    ASSERT_NEAR(pair_out[i], ref.data[i], 1e-5 * (1 + std::abs(ref.data[i]))) << "output " << i;
  params.ZeroGrad();
  nn::MatrixView d_in_view = nn::View(d_in);
  dec.mlp().Backward(nn::View(in), nn::View(k.c), pairs, cache, 1.0f, true, &d_in_view);
  for (size_t i = 0; i < pair_grads.size(); ++i) {
    ASSERT_NEAR(pair_grads[i], params.grads()[i], 1e-4 * (1 + std::abs(params.grads()[i])))
        << "weight gradient " << i;
  }
  for (int64_t l = 0; l < kLatents; ++l)
    for (int64_t j = 0; j < kLatent; ++j) {
      double sum = 0.0;
      for (int64_t i = l * kPerLatent; i < (l + 1) * kPerLatent; ++i) sum += d_in(i, j);
      EXPECT_NEAR(d_z(l, j), sum, 1e-4 * (1 + std::abs(sum))) << "latent " << l;
    }
}

TEST(PairDecoder, EqualsItsMlpOnTheConcatenatedInputs) { ExpectLikeTheMlp({8, 6}, 1); }
TEST(PairDecoder, StateDecoderOfOneHiddenLayer) { ExpectLikeTheMlp({9}, 4); }
TEST(PairDecoder, NoHiddenLayer) { ExpectLikeTheMlp({}, 2); }

// Enough pairs (30 latents x 400) for every loop to split over the threads.
TEST(PairDecoder, BitIdenticalOnOneAndTwoThreads) {
  constexpr int64_t kManyLatents = 30, kManyPairs = 400;
  std::vector<float> result[2];
  for (int threads : {1, 2}) {
    tbb::global_control ctl(tbb::global_control::max_allowed_parallelism, threads);
    nn::ParamSet params;
    PairDecoder dec(params, "decoder", kLatent, kX, {64, 32}, 1, params.AddGroup("decoder"));
    params.Allocate();
    Rng rng(8);
    dec.mlp().InitFanInUniform(0, rng);
    const Case k = MakeCase(1, rng, kManyLatents, kManyPairs);
    const nn::ConstMatrixView y = dec.Forward(nn::View(k.z), nn::View(k.x), k.step, kManyPairs);
    result[threads - 1].assign(y.data, y.data + y.rows);
    nn::RowMatrix d_z(kManyLatents, kLatent);
    params.ZeroGrad();
    dec.Backward(nn::View(k.c), nn::View(d_z));
    result[threads - 1].insert(result[threads - 1].end(), params.grads().begin(),
                               params.grads().end());
    result[threads - 1].insert(result[threads - 1].end(), d_z.data(), d_z.data() + d_z.size());
  }
  ASSERT_EQ(result[0].size(), result[1].size());
  EXPECT_EQ(std::memcmp(result[0].data(), result[1].data(), result[0].size() * sizeof(float)), 0);
}

TEST(PairDecoder, RefusesShapesThatDoNotFit) {
  nn::ParamSet params;
  PairDecoder dec(params, "decoder", kLatent, kX, {4}, 1, params.AddGroup("decoder"));
  params.Allocate();
  Rng rng(1);
  const Case k = MakeCase(1, rng);
  const std::vector<int64_t> too_few(k.step.begin(), k.step.end() - 1);
  auto refused = [&](nn::ConstMatrixView z, std::span<const int64_t> step, const char* needle) {
    apb::testing::ExpectErrorMentions(
        [&] { dec.Forward(z, nn::View(k.x), step, kPerLatent); }, needle);
  };
  refused(nn::View(k.z), too_few,
          "PairDecoder: z (7 x 3), x (11 x 5) and 279 pairs do not fit latent 3, inputs 5");
  refused(nn::View(k.x), k.step, "do not fit latent 3");  // z of the wrong width
}

}  // namespace
}  // namespace apb::rl
