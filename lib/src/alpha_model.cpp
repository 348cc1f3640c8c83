#include <directlight/alpha_model.h>
#include <directlight/error.h>
#include <directlight/file_io.h>

#include "input_checks.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <iterator>

namespace dl {

void log_features(std::span<const LuminaireFeatures> f, std::span<LogFeatures> g) {
  std::array<double, kFeatureCount> mean{};
  std::array<int, kFeatureCount> defined{};
  for (const LuminaireFeatures& l : f) {
    if (!l.contributes) continue;
    for (int k = 0; k < kFeatureCount; ++k)
      if (l.value[k] >= 0.0f) mean[k] += static_cast<double>(l.value[k]), ++defined[k];
  }
  // In double: the mean of tiny features (below float's least normal) has no float inverse.
  std::array<double, kFeatureCount> inv_mean{};
  for (int k = 0; k < kFeatureCount; ++k)
    inv_mean[k] = defined[k] > 0 && mean[k] > 0.0 ? defined[k] / mean[k] : 0.0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    g[i].fill(0.0f);
    if (!f[i].contributes) continue;
    for (int k = 0; k < kFeatureCount; ++k) {
      const float v = f[i].value[k];
      if (v >= 0.0f && inv_mean[k] > 0.0)
        g[i][k] = static_cast<float>(
            std::log(std::max(static_cast<double>(v) * inv_mean[k], kFeatureClamp)));
    }
  }
}

namespace {

// The "visibility" object of a params.json (visibility_grid.h), everything checked.
std::shared_ptr<const VisibilityGrid> load_visibility(const nlohmann::json& v, const std::string& label) {
  const std::string at = label + ": visibility: ";
  if (!v.is_object()) throw Error(at + "not an object");
  static constexpr std::string_view kKeys[] = {"cells", "min", "max", "lanes", "tree_leaf_size", "log_weights"};
  for (const auto& [key, value] : v.items())
    if (std::find(std::begin(kKeys), std::end(kKeys), key) == std::end(kKeys))
      throw Error(at + "unknown key '" + excerpt(key) + "'");
  for (std::string_view key : kKeys)
    if (!v.contains(std::string(key))) throw Error(at + "'" + std::string(key) + "' is missing");
  auto integer = [&](const nlohmann::json& j, const std::string& name, int lo, int hi) {
    if (!j.is_number_integer() || j.get<long long>() < lo || j.get<long long>() > hi)
      throw Error(at + "'" + name + "' is not an integer in [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
    return static_cast<int>(j.get<long long>());
  };
  auto triple = [&](const char* name) {
    const nlohmann::json& j = v[name];
    if (!j.is_array() || j.size() != 3) throw Error(at + "'" + name + "' is not an array of 3 numbers");
    glm::vec3 out;
    for (int a = 0; a < 3; ++a) {
      if (!j[a].is_number() || !std::isfinite(j[a].get<double>()) ||
          std::abs(j[a].get<double>()) > 1e30)
        throw Error(at + "'" + name + "' is not an array of 3 finite numbers");
      out[a] = static_cast<float>(j[a].get<double>());
    }
    return out;
  };
  auto grid = std::make_shared<VisibilityGrid>();
  grid->source = label;
  const nlohmann::json& cells = v["cells"];
  if (!cells.is_array() || cells.size() != 3)
    throw Error(at + "'cells' is not an array of 3 integers in [1, " + std::to_string(kMaxGridCells) + "]");
  for (int a = 0; a < 3; ++a) grid->cells[a] = integer(cells[a], "cells", 1, kMaxGridCells);
  grid->lo = triple("min");
  grid->hi = triple("max");
  for (int a = 0; a < 3; ++a)
    if (!(grid->lo[a] < grid->hi[a]) || !std::isfinite(grid->scale()[a]))
      throw Error(at + "'min' is not below 'max' on every axis (the grid's box is empty)");
  grid->lanes = integer(v["lanes"], "lanes", 0, kMaxVisibilityLanes);
  grid->tree_leaf_size = integer(v["tree_leaf_size"], "tree_leaf_size", 1, 64);
  const nlohmann::json& w = v["log_weights"];
  const std::size_t expected = grid->cell_count() * static_cast<std::size_t>(grid->weights());
  if (!w.is_array() || w.size() != expected)
    throw Error(at + "'log_weights' is not an array of " + std::to_string(expected) +
                " numbers (cells x (lanes + 1))");
  grid->log_weight.reserve(expected);
  for (std::size_t k = 0; k < expected; ++k) {
    if (!w[k].is_number() || !std::isfinite(w[k].get<double>()))
      throw Error(at + "'log_weights' entry " + std::to_string(k) + " is not a finite number");
    // The floor: however low a fitted weight, exp(w) >= exp(-kMaxLogVisibility).
    grid->log_weight.push_back(static_cast<float>(
        std::clamp(w[k].get<double>(), -kMaxLogVisibility, kMaxLogVisibility)));
  }
  return grid;
}

}  // namespace

AlphaModel load_alpha_model(const std::string& path) {
  // Only a regular file (never a FIFO or /dev/zero), parsed as every scene is: bounded nesting,
  // no duplicate keys, and a parser message that echoes a few hundred bytes of the input at most
  // (a 5,000-byte key made a 5,000-byte error line).
  const std::string label = detail::file_label(path);
  const nlohmann::json j = detail::parse_json(read_file(path), label);
  if (j.is_object() && j.contains("visibility")) {
    if (j.contains("parameters"))
      throw Error(label + ": both \"parameters\" and \"visibility\" (a fit is of one family; "
                  "which would render is a guess)");
    AlphaModel model;
    model.visibility = load_visibility(j["visibility"], label);
    return model;
  }
  if (!j.is_object() || !j.contains("parameters") || !j["parameters"].is_object())
    throw Error(label + ": no \"parameters\" object (a params.json written by dlfit has one)");
  const nlohmann::json& p = j["parameters"];
  for (const auto& [key, value] : p.items()) {
    bool known = false;
    for (std::string_view name : kParameterNames) known |= key == name;
    if (!known) throw Error(label + ": parameters: unknown parameter '" + excerpt(key) + "'");
  }
  AlphaModel model;
  for (std::size_t k = 0; k < kParameterCount; ++k) {
    const std::string name(kParameterNames[k]);
    if (!p.contains(name)) throw Error(label + ": parameters: '" + name + "' is missing");
    if (!p[name].is_number()) throw Error(label + ": parameters: '" + name + "' is not a number");
    const double v = p[name].get<double>();
    if (!std::isfinite(v)) throw Error(label + ": parameters: '" + name + "' is not finite");
    model.theta[k] = v;
  }
  for (std::size_t k = 0; k < kParameterCount; ++k) {
    if (k == kParameterFloor) continue;
    const double bound = k == kParameterSun ? kMaxSunBias : kMaxExponent;
    if (std::abs(model.theta[k]) > bound)
      throw Error(label + ": parameters: '" + std::string(kParameterNames[k]) + "' is " +
                  std::to_string(model.theta[k]) + ", outside [-" + std::to_string(int(bound)) +
                  ", " + std::to_string(int(bound)) + "]");
  }
  const double floor = model.theta[kParameterFloor];
  if (!(floor >= kMinFloor && floor <= 1.0))
    throw Error(label + ": parameters: 'floor' is " + std::to_string(floor) +
                ", outside [0.001, 1] (a floor of 0 would break the false-zero rule)");
  return model;
}

}  // namespace dl
