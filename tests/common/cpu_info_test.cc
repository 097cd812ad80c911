// CpuModelFrom: the first processor's model name, family and model out of /proc/cpuinfo.
#include "common/cpu_info.h"

#include <gtest/gtest.h>

#include <sstream>

namespace apb {
namespace {

TEST(CpuInfo, ReadsTheFirstProcessorOnly) {
  std::istringstream text(
      "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 26\nmodel\t\t: 2\n"
      "model name\t: AMD EPYC 9B45  \nstepping\t: 1\n\n"
      "processor\t: 1\ncpu family\t: 6\nmodel\t\t: 85\nmodel name\t: Other CPU\n");
  EXPECT_EQ(CpuModelFrom(text), "AMD EPYC 9B45 (family 26, model 2)");
}

TEST(CpuInfo, KeepsWhatIsThere) {
  std::istringstream name_only("model name : Some CPU\n");
  EXPECT_EQ(CpuModelFrom(name_only), "Some CPU");
  std::istringstream arm("processor : 0\nBogoMIPS : 50.00\nCPU part : 0xd0c\n");
  EXPECT_EQ(CpuModelFrom(arm), "");
}

TEST(CpuInfo, ThisMachineHasAName) { EXPECT_FALSE(CpuModel().empty()); }

}  // namespace
}  // namespace apb
