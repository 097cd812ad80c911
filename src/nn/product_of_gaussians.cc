#include "nn/product_of_gaussians.h"

#include <tbb/parallel_for.h>

#include <string>

#include "common/error.h"

namespace apb::nn {
namespace {

// The number of tasks, after checking the offsets and the shapes every call shares.
int64_t CheckTasks(const char* fn, ConstMatrixView mean, ConstMatrixView var,
                   std::span<const int64_t> offsets, ConstMatrixView out_mean,
                   ConstMatrixView out_var) {
  if (offsets.size() < 2 || offsets.front() != 0)
    throw Error(std::string("nn: ") + fn + ": offsets must start at 0 and name >= 1 task");
  for (size_t k = 1; k < offsets.size(); ++k)
    if (offsets[k] <= offsets[k - 1])
      throw Error(std::string("nn: ") + fn + ": task " + std::to_string(k - 1) +
                  " has no factor rows");
  const int64_t tasks = static_cast<int64_t>(offsets.size()) - 1, dim = mean.cols;
  CheckShape("ProductOfGaussians mean", mean, offsets.back(), dim);
  CheckShape("ProductOfGaussians var", var, offsets.back(), dim);
  CheckShape("ProductOfGaussians out_mean", out_mean, tasks, dim);
  CheckShape("ProductOfGaussians out_var", out_var, tasks, dim);
  return tasks;
}

}  // namespace

void ProductOfGaussians(ConstMatrixView mean, ConstMatrixView var,
                        std::span<const int64_t> offsets, MatrixView out_mean,
                        MatrixView out_var) {
  const int64_t tasks = CheckTasks("ProductOfGaussians", mean, var, offsets, out_mean, out_var);
  const int64_t dim = mean.cols;
  tbb::parallel_for(int64_t{0}, tasks, [&](int64_t k) {
    for (int64_t j = 0; j < dim; ++j) {
      double precision = 0.0, weighted = 0.0;
      for (int64_t r = offsets[k]; r < offsets[k + 1]; ++r) {
        const double v = var.Row(r)[j];
        if (!(v > 0.0))
          throw Error("nn: ProductOfGaussians: var row " + std::to_string(r) + " is not > 0");
        precision += 1.0 / v;
        weighted += mean.Row(r)[j] / v;
      }
      out_var.Row(k)[j] = static_cast<float>(1.0 / precision);
      out_mean.Row(k)[j] = static_cast<float>(weighted / precision);
    }
  });
}

void ProductOfGaussiansBackward(ConstMatrixView mean, ConstMatrixView var,
                                std::span<const int64_t> offsets, ConstMatrixView out_mean,
                                ConstMatrixView out_var, ConstMatrixView d_out_mean,
                                ConstMatrixView d_out_var, MatrixView d_mean, MatrixView d_var) {
  const int64_t tasks =
      CheckTasks("ProductOfGaussiansBackward", mean, var, offsets, out_mean, out_var);
  const int64_t rows = offsets.back(), dim = mean.cols;
  CheckShape("ProductOfGaussiansBackward d_out_mean", d_out_mean, tasks, dim);
  CheckShape("ProductOfGaussiansBackward d_out_var", d_out_var, tasks, dim);
  if (d_mean.data != nullptr) CheckShape("ProductOfGaussiansBackward d_mean", d_mean, rows, dim);
  if (d_var.data != nullptr) CheckShape("ProductOfGaussiansBackward d_var", d_var, rows, dim);
  tbb::parallel_for(int64_t{0}, tasks, [&](int64_t k) {
    for (int64_t j = 0; j < dim; ++j) {
      const double pv = out_var.Row(k)[j], pm = out_mean.Row(k)[j];
      const double dm = d_out_mean.Row(k)[j], dv = d_out_var.Row(k)[j];
      for (int64_t r = offsets[k]; r < offsets[k + 1]; ++r) {
        const double v = var.Row(r)[j];
        if (d_mean.data != nullptr) d_mean.Row(r)[j] = static_cast<float>(dm * pv / v);
        if (d_var.data != nullptr)
          d_var.Row(r)[j] =
              static_cast<float>((dv * pv * pv + dm * pv * (pm - mean.Row(r)[j])) / (v * v));
      }
    }
  });
}

}  // namespace apb::nn
