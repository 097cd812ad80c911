#include "nn/concat.h"

#include <cstring>
#include <string>

#include "common/error.h"
#include "nn/row_blocks.h"

namespace apb::nn {
namespace {

// Throws apb::Error unless every view has `rows` rows and the widths sum to `cols`; a null
// view (a skipped gradient) is allowed where `allow_null`.
template <class View>
void CheckViews(const char* fn, std::span<const View> views, int64_t rows, int64_t cols,
                bool allow_null) {
  int64_t sum = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    const View& x = views[v];
    if ((x.data == nullptr && !allow_null) || (x.data != nullptr && x.rows != rows) ||
        x.cols <= 0) {
      throw Error(std::string("nn: ") + fn + " view " + std::to_string(v) + " has shape (" +
                  std::to_string(x.rows) + " x " + std::to_string(x.cols) + "), expected " +
                  std::to_string(rows) + " rows");
    }
    sum += x.cols;
  }
  if (sum != cols) {
    throw Error(std::string("nn: ") + fn + " views are " + std::to_string(sum) +
                " columns wide, the buffer " + std::to_string(cols));
  }
}

template <bool kAdd>
void Split(const char* fn, ConstMatrixView in, std::span<const MatrixView> views) {
  CheckShape(fn, in, in.rows, in.cols);
  CheckViews(fn, views, in.rows, in.cols, true);
  internal::ForRowBlocks(in.rows, 1, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* src = in.Row(r);
      for (const MatrixView& v : views) {
        if (v.data != nullptr) {
          float* dst = v.Row(r);
          if constexpr (kAdd) {
            for (int64_t j = 0; j < v.cols; ++j) dst[j] += src[j];
          } else {
            std::memcpy(dst, src, v.cols * sizeof(float));
          }
        }
        src += v.cols;
      }
    }
  });
}

}  // namespace

void ConcatColumns(std::span<const ConstMatrixView> views, MatrixView out) {
  CheckShape("ConcatColumns out", out, out.rows, out.cols);
  CheckViews("ConcatColumns", views, out.rows, out.cols, false);
  internal::ForRowBlocks(out.rows, 1, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      float* dst = out.Row(r);
      for (const ConstMatrixView& v : views) {
        std::memcpy(dst, v.Row(r), v.cols * sizeof(float));
        dst += v.cols;
      }
    }
  });
}

void ConcatColumns(std::initializer_list<ConstMatrixView> views, MatrixView out) {
  ConcatColumns(std::span<const ConstMatrixView>(views.begin(), views.size()), out);
}

void SplitColumns(ConstMatrixView in, std::span<const MatrixView> views) {
  Split<false>("SplitColumns", in, views);
}
void SplitColumns(ConstMatrixView in, std::initializer_list<MatrixView> views) {
  SplitColumns(in, std::span<const MatrixView>(views.begin(), views.size()));
}
void AddSplitColumns(ConstMatrixView in, std::span<const MatrixView> views) {
  Split<true>("AddSplitColumns", in, views);
}
void AddSplitColumns(ConstMatrixView in, std::initializer_list<MatrixView> views) {
  AddSplitColumns(in, std::span<const MatrixView>(views.begin(), views.size()));
}

}  // namespace apb::nn
