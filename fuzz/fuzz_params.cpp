// libFuzzer target: the params.json reader of fitted alpha (dl::load_alpha_model), which
// dlrender --alpha fitted:PARAMS.json calls. What it accepts must be finite, and a visibility
// grid indexable.

#include "fuzz_support.h"

#include <directlight/alpha_model.h>

#include <cmath>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = dl::fuzz::put_file("params.json", {reinterpret_cast<const char*>(data), size});
  try {
    const dl::AlphaModel model = dl::load_alpha_model(file.string());
    for (const double v : model.theta)
      if (!std::isfinite(v)) dl::fuzz::broken("a parameter is not finite");
    // A visibility grid: its weights within the floor's bounds, as many as its cells ask, and
    // every point (far outside the box too) in a cell that exists.
    if (const auto& g = model.visibility) {
      if (g->log_weight.size() != g->cell_count() * static_cast<std::size_t>(g->weights()))
        dl::fuzz::broken("log weights != cells x (lanes + 1)");
      for (const float w : g->log_weight)
        if (!(std::abs(double(w)) <= dl::kMaxLogVisibility + 1e-6)) dl::fuzz::broken("a log weight past the floor");
      for (const glm::vec3 p : {g->lo, g->hi, glm::vec3(-1e30f), glm::vec3(1e30f), 0.5f * (g->lo + g->hi)})
        if (g->cell(p) >= g->cell_count()) dl::fuzz::broken("a point's cell is out of range");
    }
  } catch (const dl::Error& e) {
    dl::fuzz::check_message(e);
  }
  return 0;
}
