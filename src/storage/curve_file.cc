#include "storage/curve_file.h"

#include <cstdio>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/file_checks.h"
#include "storage/hdf5.h"
#include "storage/hdf5_atomic.h"

namespace apb::storage {
namespace {

size_t NumLearners(const Curve& c) { return c.returns.empty() ? 0 : c.returns[0].size(); }

void CheckShape(const Curve& c) {
  if (c.steps.size() != c.returns.size())
    throw Error("curve: " + std::to_string(c.steps.size()) + " steps but " +
                std::to_string(c.returns.size()) + " rows of returns");
  for (const auto& row : c.returns)
    if (row.size() != NumLearners(c)) throw Error("curve: rows of returns differ in length");
}

}  // namespace

void WriteTextFileAtomically(const std::string& path, const std::string& text) {
  WriteAtomically(path, [&](const std::string& tmp) { WriteFileBytes(tmp, text); });
}

void WriteCurveCsv(const std::string& path, const Curve& curve) {
  CheckShape(curve);
  std::ostringstream s;
  s << "step,learner," << curve.quantity << "\n";
  s.precision(10);
  for (size_t e = 0; e < curve.steps.size(); ++e)
    for (size_t k = 0; k < NumLearners(curve); ++k)
      s << curve.steps[e] << ',' << k << ',' << curve.returns[e][k] << '\n';
  WriteTextFileAtomically(path, s.str());
}

void WriteCurveHdf5(const std::string& path, const Curve& curve) {
  CheckShape(curve);
  h5::CreateAtomically(path, [&](h5::File& f) {
    const hsize_t e = curve.steps.size(), n = NumLearners(curve);
    f.Write<int64_t>("steps", curve.steps, {e});
    std::vector<double> flat;
    flat.reserve(e * n);
    for (const auto& row : curve.returns) flat.insert(flat.end(), row.begin(), row.end());
    f.Write<double>("returns", flat, {e, n});
    for (const auto& [key, value] : curve.attributes) f.WriteAttribute("/", key, value);
  });
}

Curve ReadCurveHdf5(const std::string& path) {
  h5::File f = h5::File::OpenReadOnly(path);
  Curve c;
  h5::Shape steps_shape, returns_shape;
  c.steps = f.ReadAll<int64_t>("steps", &steps_shape);
  const std::vector<double> flat = f.ReadAll<double>("returns", &returns_shape);
  if (returns_shape.size() != 2 || returns_shape[0] != c.steps.size())
    f.Fail("returns", "shape " + h5::ShapeString(returns_shape) + " does not match /steps " +
                          h5::ShapeString(steps_shape));
  const size_t n = returns_shape[1];
  for (size_t e = 0; e < c.steps.size(); ++e)
    c.returns.emplace_back(flat.begin() + e * n, flat.begin() + (e + 1) * n);
  return c;
}

}  // namespace apb::storage
