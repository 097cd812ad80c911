// A layer input made of several views side by side, e.g. [s | a | z] into PEARL's Q(s, a, z)
// and V(s, z), [s | φ] into CAVIA's policy: ConcatColumns copies the views into a caller-owned
// (rows x sum of widths) buffer, the first layer runs one GEMM over it, and SplitColumns hands
// the layer's input gradient back to each view (PEARL's dQ/dz trains its encoder, CAVIA's
// d/dφ is its inner loop).
// Why a copy rather than a first layer that multiplies each view by its column block of W: the
// copy moves rows x in floats against the first GEMM's rows x in x out multiply-adds (0.3% at
// out = 300); one GEMM with k = in packs and runs better than one per thin view (z has 5
// columns); and Mlp, StackedAffine and their functional forms stay unchanged.
// Rows are copied in parallel blocks; copies are exact, so any split gives the same bits.
#pragma once

#include <initializer_list>
#include <span>

#include "nn/tensor.h"

namespace apb::nn {

// out (rows x sum_v cols_v) = [views[0] | views[1] | ...], every view (rows x cols_v).
void ConcatColumns(std::span<const ConstMatrixView> views, MatrixView out);
void ConcatColumns(std::initializer_list<ConstMatrixView> views, MatrixView out);

// views[v] (rows x cols_v) = in's columns of view v, OVERWRITTEN; a view with null data is
// skipped (its columns still count). The widths must sum to in.cols.
void SplitColumns(ConstMatrixView in, std::span<const MatrixView> views);
void SplitColumns(ConstMatrixView in, std::initializer_list<MatrixView> views);
// The same, accumulating (+=): PEARL's d/dz summed over Q1 and Q2.
void AddSplitColumns(ConstMatrixView in, std::span<const MatrixView> views);
void AddSplitColumns(ConstMatrixView in, std::initializer_list<MatrixView> views);

}  // namespace apb::nn
