#pragma once
// Opens the configured datasets: several training sets become one (concatenated), and
// max_pairs keeps the first K pairs. A missing dataset is a clear error naming it.
#include <memory>
#include <vector>

#include "data/dataset.h"
#include "train/train_config.h"

namespace occ::train {

std::shared_ptr<const data::Dataset> open_training_set(const std::vector<DatasetRef>& refs);
std::shared_ptr<const data::Dataset> open_dataset_ref(const DatasetRef& ref);

}  // namespace occ::train
