#pragma once
// What a render is made with, as one value (the render's options and how its alpha was named),
// and the same as named settings. dlrender fills one RenderSettings from its flags, renders with
// it, and writes its settings() into the EXR metadata (as dl:NAME) and into --stats-json (as NAME),
// which is what dlbatch --skip-existing compares; the three cannot drift apart.

#include <directlight/export.h>
#include <directlight/render.h>

#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace dl {

struct DL_API RenderSettings {
  RenderOptions render;
  // How the alpha strategy was asked for, when more than its name ("fitted:params.json");
  // empty: to_string(render.estimator.alpha).
  std::string alpha_text;
};

using SettingValue = std::variant<int, std::string>;

// The settings by name, in a fixed order: spp, seed, sampler, mode (resolved for `lights`: never
// `auto`), alpha, treeLeafSize (with the tree alone), falseZeroGuard, mis, emitted, shadowRays,
// triangleSampling, sphereSampling. Counts are ints, the rest text ("on"/"off" for switches; the
// seed as decimal text, since it is 64-bit).
DL_API std::vector<std::pair<std::string, SettingValue>> settings(const RenderSettings& s,
                                                                  const LightSet& lights);

}  // namespace dl
