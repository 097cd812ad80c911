// The main of the benchmark programs whose figures go next to a peer's: the output's context
// names the CPU and the GEMM kernel, since results depend on both ("cpu: ...", "gemm: ...").
#include <benchmark/benchmark.h>

#include "common/cpu_info.h"
#include "nn/gemm.h"

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("cpu", apb::CpuModel());
  benchmark::AddCustomContext("gemm", apb::nn::GemmKernelName());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
