// libFuzzer target: the params.json reader of fitted alpha (dl::load_alpha_model), which
// dlrender --alpha fitted:PARAMS.json calls. What it accepts must be finite.

#include "fuzz_support.h"

#include <directlight/alpha_model.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = dl::fuzz::put_file("params.json", {reinterpret_cast<const char*>(data), size});
  try {
    const dl::AlphaModel model = dl::load_alpha_model(file.string());
    for (const double v : model.theta)
      if (!std::isfinite(v)) dl::fuzz::broken("a parameter is not finite");
  } catch (const dl::Error& e) {
    dl::fuzz::check_message(e);
  }
  return 0;
}
