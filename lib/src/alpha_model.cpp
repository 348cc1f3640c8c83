#include <directlight/alpha_model.h>
#include <directlight/error.h>
#include <directlight/file_io.h>

#include "input_checks.h"

#include <nlohmann/json.hpp>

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

AlphaModel load_alpha_model(const std::string& path) {
  // Only a regular file (never a FIFO or /dev/zero), parsed as every scene is: bounded nesting,
  // no duplicate keys, and a parser message that echoes a few hundred bytes of the input at most
  // (a 5,000-byte key made a 5,000-byte error line).
  const std::string label = detail::file_label(path);
  const nlohmann::json j = detail::parse_json(read_file(path), label);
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
