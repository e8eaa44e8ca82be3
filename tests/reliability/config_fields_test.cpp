// Every field of the training and model configs, given a value of the wrong type, is refused
// with a ConfigError that names the field (docs/RELIABILITY.md, promise 2). The fields come
// from the configs' own to_json(), so a field added later is covered without a new test.
#include <gtest/gtest.h>

#include "net/config.h"
#include "train/adapt_config.h"
#include "train/train_config.h"

namespace occ::train {
namespace {

using nlohmann::json;

// Values of the wrong type for a field whose default is `v`.
std::vector<json> wrong_values(const json& v) {
  if (v.is_boolean()) return {1, "true"};
  if (v.is_number_integer()) return {true, "7", 1.5, json::array()};
  if (v.is_number()) return {true, "0.5", json::object()};
  if (v.is_string()) return {5, true, json::array()};
  return {};
}

// Each leaf of `j` with its dotted path (list items by index); nested objects recursed.
void leaves(const json& j, const std::string& path,
            std::vector<std::pair<std::string, json>>& out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string p = path.empty() ? it.key() : path + "." + it.key();
    if (it->is_object())
      leaves(*it, p, out);
    else if (it->is_array() && !it->empty() && it->front().is_object())
      for (size_t i = 0; i < it->size(); ++i) leaves((*it)[i], p + "." + std::to_string(i), out);
    else
      out.push_back({p, *it});
  }
}

json& at_path(json& j, const std::string& path) {
  json* cur = &j;
  size_t s = 0;
  for (;;) {
    const size_t d = path.find('.', s);
    const std::string k = path.substr(s, d == std::string::npos ? std::string::npos : d - s);
    cur = cur->is_array() ? &(*cur)[std::stoul(k)] : &(*cur)[k];
    if (d == std::string::npos) return *cur;
    s = d + 1;
  }
}

TEST(ConfigFields, EveryTrainingFieldOfTheWrongTypeIsRefusedByName) {
  TrainConfig base = TrainConfig::defaults();
  json j = base.to_json();
  j.erase("model");  // its own test below
  j["val"] = json{{"kind", "chairs"}, {"root", "r"}, {"split", "val"}, {"max_pairs", 4}};
  j["stages"][1]["train"] = json::array({j["val"]});  // a stage's own sets (written where set)
  std::vector<std::pair<std::string, json>> fields;
  leaves(j, "", fields);
  ASSERT_GT(fields.size(), 30u);
  int checked = 0;
  for (const auto& [path, value] : fields) {
    for (const json& bad : wrong_values(value)) {
      json k = j;
      at_path(k, path) = bad;
      SCOPED_TRACE(path + " = " + bad.dump());
      // The message names the field's last key (list items are written "stages[0].lr").
      const std::string key = path.substr(path.rfind('.') + 1);
      try {
        TrainConfig::from_json(k, base);
        ADD_FAILURE() << "accepted";
      } catch (const net::ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 80);
}

TEST(ConfigFields, EveryAdaptationFieldOfTheWrongTypeIsRefusedByName) {
  AdaptConfig base;
  base.refine = true;  // a bool, so that its wrong types are tried too
  const json j = base.to_json();
  std::vector<std::pair<std::string, json>> fields;
  leaves(j, "", fields);
  ASSERT_GT(fields.size(), 25u);
  int checked = 0;
  for (const auto& [path, value] : fields)
    for (const json& bad : wrong_values(value)) {
      json k = j;
      at_path(k, path) = bad;
      SCOPED_TRACE(path + " = " + bad.dump());
      try {
        AdaptConfig::from_json(k);
        ADD_FAILURE() << "accepted";
      } catch (const net::ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("adapt." + path), std::string::npos) << e.what();
      }
      ++checked;
    }
  EXPECT_GT(checked, 60);
}

TEST(ConfigFields, EveryModelFieldOfTheWrongTypeIsRefusedByName) {
  const json j = net::ModelConfig::preset_named("lite").to_json();
  for (auto it = j.begin(); it != j.end(); ++it) {
    std::vector<json> bad = wrong_values(*it);
    if (it->is_array()) bad = {true, "7", json::array({1.5}), json::array({true})};
    for (const json& b : bad) {
      json k = j;
      k[it.key()] = b;
      SCOPED_TRACE(it.key() + " = " + b.dump());
      try {
        net::ModelConfig::from_json(k);
        ADD_FAILURE() << "accepted";
      } catch (const net::ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find(it.key()), std::string::npos) << e.what();
      }
    }
  }
}

TEST(ConfigFields, IntegersAreNotNarrowedOrWrapped) {
  for (const json& v : {json(4294967297ll), json(-1), json(2147483648ll)}) {
    json j = {{"log_interval", v}};
    EXPECT_THROW(TrainConfig::from_json(j), net::ConfigError) << v.dump();
  }
  EXPECT_THROW(TrainConfig::from_json(json{{"seed", -1}}), net::ConfigError);
  EXPECT_EQ(TrainConfig::from_json(json{{"seed", 18446744073709551615ull}}).seed,
            18446744073709551615ull);
  EXPECT_EQ(TrainConfig::from_json(json{{"batch", 3}}).batch, 3);
}

}  // namespace
}  // namespace occ::train
