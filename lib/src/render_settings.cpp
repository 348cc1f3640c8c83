#include <directlight/render_settings.h>

namespace dl {

std::vector<std::pair<std::string, SettingValue>> settings(const RenderSettings& s,
                                                           const LightSet& lights) {
  const RenderOptions& r = s.render;
  const EstimatorOptions& e = r.estimator;
  auto on = [](bool b) { return std::string(b ? "on" : "off"); };
  std::vector<std::pair<std::string, SettingValue>> out = {
      {"spp", r.spp},
      {"seed", std::to_string(r.seed)},
      {"sampler", std::string(to_string(r.sampler))},
      {"mode", std::string(to_string(resolve_mode(e.mode, lights, e.alpha)))},
      {"alpha", s.alpha_text.empty() ? std::string(to_string(e.alpha)) : s.alpha_text}};
  if (e.alpha == AlphaStrategy::Tree) out.emplace_back("treeLeafSize", e.tree_leaf_size);
  out.emplace_back("falseZeroGuard", on(e.false_zero_guard));
  out.emplace_back("mis", on(e.mis));
  out.emplace_back("emitted", on(r.emitted));
  out.emplace_back("shadowRays", e.shadow_rays);
  if (resolve_mode(e.mode, lights, e.alpha) == EstimatorMode::SunPlusUnion)
    out.emplace_back("sunRays", e.sun_rays);
  out.emplace_back("triangleSampling", std::string(to_string(e.densities.triangles)));
  out.emplace_back("sphereSampling", std::string(to_string(e.densities.spheres)));
  return out;
}

}  // namespace dl
