// The CPU a program runs on, for `apb --version` and run records: the GEMM kernels differ
// between instruction sets (docs/conventions.md), so a result names the machine it came from.
#pragma once

#include <fstream>
#include <istream>
#include <string>

namespace apb {

// "<model name> (family F, model M)" of the first processor in a /proc/cpuinfo text (x86
// Linux), with the parts that are there; "" if it names none of them.
inline std::string CpuModelFrom(std::istream& cpuinfo) {
  std::string name, family, model, line;
  auto value = [&](const char* key) -> std::string {
    if (line.rfind(key, 0) != 0) return "";
    const size_t colon = line.find(':');
    if (colon == std::string::npos ||
        line.find_first_not_of(" \t", std::string(key).size()) != colon)
      return "";
    const size_t begin = line.find_first_not_of(" \t", colon + 1);
    return begin == std::string::npos
               ? ""
               : line.substr(begin, line.find_last_not_of(" \t") + 1 - begin);
  };
  while (std::getline(cpuinfo, line)) {
    if (line.empty() && !(name.empty() && family.empty() && model.empty())) break;  // 1st CPU
    if (std::string v = value("model name"); !v.empty()) name = v;
    if (std::string v = value("cpu family"); !v.empty()) family = v;
    if (std::string v = value("model"); !v.empty()) model = v;
  }
  std::string ids;
  if (!family.empty()) ids = "family " + family;
  if (!model.empty()) ids += (ids.empty() ? "model " : ", model ") + model;
  if (ids.empty()) return name;
  return name.empty() ? ids : name + " (" + ids + ")";
}

// This machine's CPU from /proc/cpuinfo, or "unknown".
inline std::string CpuModel() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string model = CpuModelFrom(cpuinfo);
  return model.empty() ? "unknown" : model;
}

}  // namespace apb
