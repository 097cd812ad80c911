// apb: meta-reinforcement learning with an adaptive policy backbone, on multicore CPUs.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/cpu_info.h"
#include "common/error.h"
#include "nn/gemm.h"
#include "tool/commands.h"
#include "tool/invocation.h"
#include "tool/world.h"

namespace {

// Under mpirun an error on one rank must end every rank (the others would wait for it in the
// next collective): the world communicator prints it with the rank and aborts the job.
int Fail(int status, const std::string& message) {
  apb::dist::Communicator& world = apb::tool::World();
  if (world.size() > 1) world.ReportFatal(message);
  std::fprintf(stderr, "%s\n", message.c_str());
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    apb::tool::SetWorld(apb::dist::MakeWorldCommunicator(&argc, &argv));
  } catch (const apb::Error& e) {
    std::fprintf(stderr, "apb: error: %s\n", e.what());
    return 1;
  }
  CLI::App app{"apb: Adaptive Policy Backbone meta-RL on multicore CPUs (version " APB_VERSION ")"};
  app.require_subcommand(1);
  // the machine and kernel a result depends on (docs/conventions.md: ISAs differ in the bits)
  app.set_version_flag("--version", [] {
    return std::string("apb ") + APB_VERSION + "\ncpu: " + apb::CpuModel() +
           "\ngemm: " + apb::nn::GemmKernelName();
  });
  apb::tool::RegisterBenchSim(app);
  apb::tool::RegisterTd3(app);
  apb::tool::RegisterSac(app);
  apb::tool::RegisterMetaTrain(app);
  apb::tool::RegisterAdapt(app);
  apb::tool::RegisterTheory(app);
  apb::tool::RegisterCoverage(app);
  apb::tool::RegisterCollect(app);
  apb::tool::RegisterExport(app);
  apb::tool::RegisterBc(app);
  apb::tool::RegisterVaribad(app);
  apb::tool::RegisterPearl(app);
  apb::tool::RegisterMaml(app);
  apb::tool::RegisterMetaDt(app);
  apb::tool::RecordInvocation({argv + 1, argv + argc});
  try {
    const std::string command = argc > 1 ? argv[1] : "";
    const bool multi_rank = command == "meta-train" || command == "pearl";
    if (apb::tool::World().size() > 1 && !multi_rank && command.rfind("-", 0) != 0)
      throw apb::Error("apb " + command + " runs in one process; of the commands, only " +
                       "meta-train and pearl run over several MPI ranks (run it without mpirun)");
    if (argc >= 4 && std::string(argv[2]) == "--resume") {
      // `apb <command> --resume DIR [--steps N ...]`: the run's own command line, continued
      std::vector<std::string> args =
          apb::tool::ResumeArguments(argv[1], argv[3], {argv + 4, argv + argc});
      apb::tool::RecordInvocation(args);
      std::reverse(args.begin(), args.end());  // CLI11 consumes from the back
      app.parse(args);
    } else {
      app.parse(argc, argv);
    }
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const apb::Error& e) {
    return Fail(1, std::string("apb: error: ") + e.what());
  } catch (const std::bad_alloc&) {
    // readers check sizes from files before allocating; what is left is a flag or a file
    // that is simply too large for this machine's memory
    return Fail(1, std::string("apb: error: out of memory in 'apb ") + (argc > 1 ? argv[1] : "") +
                       "' (a size given by a flag, preset or file too large for this machine?)");
  } catch (const std::filesystem::filesystem_error& e) {
    return Fail(1, std::string("apb: error: ") + e.what());  // names the path
  } catch (const std::exception& e) {
    return Fail(2, std::string("apb: unexpected error: ") + e.what());
  }
  apb::tool::SetWorld(apb::dist::MakeLocalCommunicator());  // ends MPI, if it ran
  return 0;
}
