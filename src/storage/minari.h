// Export of a dataset (dataset.h) to the Minari layout that Minari 0.4 and 0.5 both load:
// DIR/data/main_data.hdf5 with one group episode_<i> per episode (observations
// (T+1 x obs_dim), actions (T x act_dim), rewards (T), terminations, truncations (T) bool,
// attributes id and total_steps) and the dataset metadata twice: as attributes on "/" (what
// Minari 0.4 reads: variable-length str texts, the spaces serialized as JSON) and in
// DIR/data/metadata.json (what Minari 0.5 reads, with data_format and minari_version).
// See docs/datasets.md; scripts/check_minari.py reads it as both loaders do.
#pragma once

#include <string>

#include "storage/dataset.h"

namespace apb::storage {

// "apb-<family>-v0": an id both Minari versions parse (ENV-NAME-vN).
std::string DefaultMinariId(const std::string& family);

// `dataset_id` e.g. "apb-cheetah-vel-v0" (ENV-NAME-vN; throws naming it otherwise). The files
// are written into DIR/data.partial and that replaces DIR/data whole, so DIR/data is always
// the previous export, absent, or the new one. Throws for non-finite values.
void ExportMinari(const Dataset& data, const std::string& dataset_id, const std::string& dir);

}  // namespace apb::storage
