#pragma once
// Strict JSON readers shared by the configs of train/ (the training run, test-time
// adaptation): a field that is not exactly its type, or a key no config knows, is a
// ConfigError naming it by its full path ("stages[0].lr", "adapt.augment.hue").
#include <fmt/format.h>

#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>

#include "loss/unsupervised.h"
#include "net/config.h"
#include "net/json_read.h"

namespace occ::train {

// Reads j[key] into out when present (net/json_read.h: no bool as a number, no 1.5 as 1).
template <class T>
void field(const nlohmann::json& j, const std::string& path, const char* key, T& out) {
  if (!j.contains(key)) return;
  if (!net::json_read(j.at(key), out))
    throw net::ConfigError(fmt::format("config field '{}{}' must be {}, is {}", path, key,
                                       net::JsonKind<T>::name(), j.at(key).dump()));
}

// j must be an object whose keys are all in `keys`.
void only(const nlohmann::json& j, const std::string& path,
          std::initializer_list<const char*> keys);

// The "lambdas" object; `path` ends in '.' ("stages[0].lambdas.").
void lambdas_from_json(const nlohmann::json& j, const std::string& path, loss::Lambdas& l);
nlohmann::json lambdas_to_json(const loss::Lambdas& l);

}  // namespace occ::train
