#pragma once
// Opens the configured datasets: several training sets become one (concatenated), and
// max_pairs keeps the first K pairs. A missing dataset is a clear error naming it.
#include <memory>
#include <vector>

#include "data/dataset.h"
#include "data/loader.h"
#include "train/train_config.h"

namespace occ::train {

std::shared_ptr<const data::Dataset> open_training_set(const std::vector<DatasetRef>& refs);
std::shared_ptr<const data::Dataset> open_dataset_ref(const DatasetRef& ref);

// The loader's configuration for a training config: batch, seed, threads, crop, margin and
// augmentation; a stop signal ends a wait for a batch. One process, all of the batch (the
// trainer sets the shard of a data-parallel rank).
data::LoaderConfig loader_config(const TrainConfig& cfg);

}  // namespace occ::train
