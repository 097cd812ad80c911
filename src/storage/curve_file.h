// Evaluation curves on disk: one CSV (step, learner, return; one row per point and learner)
// and one HDF5 file (/steps (E), /returns (E x learners), attributes: the resolved config
// text and the run's identity). Both are written to a temporary name and renamed into place,
// so a crash never leaves a half-written file under the final name.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace apb::storage {

struct Curve {
  std::vector<int64_t> steps;                // (E) environment steps per learner
  std::vector<std::vector<double>> returns;  // (E x learners) mean evaluation return
  std::map<std::string, std::string> attributes;  // written as string attributes on "/"
  std::string quantity = "return";  // the values' name: the CSV's third column
};

void WriteCurveCsv(const std::string& path, const Curve& curve);
void WriteCurveHdf5(const std::string& path, const Curve& curve);
Curve ReadCurveHdf5(const std::string& path);

// Writes `text` to `path` through a temporary file and a rename.
void WriteTextFileAtomically(const std::string& path, const std::string& text);

}  // namespace apb::storage
