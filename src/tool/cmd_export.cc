// apb export: converts a dataset (docs/datasets.md) to another ecosystem's layout.
#include <cstdio>
#include <memory>
#include <string>

#include "common/error.h"
#include "storage/dataset.h"
#include "storage/minari.h"
#include "tool/commands.h"

namespace apb::tool {
namespace {

struct ExportFlags {
  std::string in, out, format = "minari", dataset_id;
};

void Run(const ExportFlags& f) {
  if (f.format != "minari") throw Error("export: --format must be minari, not " + f.format);
  const storage::Dataset d = storage::ReadDataset(f.in);
  const std::string id =
      f.dataset_id.empty() ? storage::DefaultMinariId(d.info.task_family) : f.dataset_id;
  storage::ExportMinari(d, id, f.out);
  std::printf("wrote %s/data/{main_data.hdf5,metadata.json} (Minari dataset %s): %zu episodes, "
              "%lld steps\n",
              f.out.c_str(), id.c_str(), d.episode_starts.size(),
              static_cast<long long>(d.size()));
}

}  // namespace

void RegisterExport(CLI::App& app) {
  auto f = std::make_shared<ExportFlags>();
  CLI::App* cmd = app.add_subcommand("export", "Convert a dataset to another layout");
  cmd->add_option("--in", f->in, "dataset file written by apb collect or --dump")->required();
  cmd->add_option("--format", f->format, "output layout: minari");
  cmd->add_option("--dataset-id", f->dataset_id, "Minari dataset id ENV-NAME-vN (default apb-<family>-v0)");
  cmd->add_option("--out", f->out, "output directory (DIR/data is replaced)")->required();
  cmd->callback([f] { Run(*f); });
}

}  // namespace apb::tool
