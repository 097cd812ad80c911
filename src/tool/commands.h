// Subcommands of the `apb` tool. Each lives in its own cmd_<name>.cc and adds itself to the app.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace apb::tool {

void RegisterBenchSim(CLI::App& app);  // apb bench-sim
void RegisterTd3(CLI::App& app);       // apb td3
void RegisterSac(CLI::App& app);       // apb sac
void RegisterMetaTrain(CLI::App& app); // apb meta-train
void RegisterAdapt(CLI::App& app);     // apb adapt
void RegisterTheory(CLI::App& app);  // apb theory
void RegisterCoverage(CLI::App& app);  // apb coverage
void RegisterCollect(CLI::App& app);  // apb collect
void RegisterExport(CLI::App& app);   // apb export
void RegisterBc(CLI::App& app);       // apb bc
void RegisterVaribad(CLI::App& app);  // apb varibad
void RegisterPearl(CLI::App& app);    // apb pearl
void RegisterMaml(CLI::App& app);     // apb maml
void RegisterMetaDt(CLI::App& app);   // apb meta-dt
void RegisterMetaDtCollect(CLI::App& meta_dt);  // apb meta-dt collect (stage 0)
// A Meta-DT preset: a bundled name (data/presets/meta_dt/NAME.toml) or a file path.
std::string MetaDtPresetPath(const std::string& name);

}  // namespace apb::tool
