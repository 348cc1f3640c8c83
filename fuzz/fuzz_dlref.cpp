// libFuzzer target: the .dlref reader (dl::read_reference_data, docs/alpha_fitting.md). What it
// returns must hold as many entries as its header promises, with the moments it vouches for.

#include "fuzz_support.h"

#include <directlight/reference_data.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = dl::fuzz::put_file("data.dlref", {reinterpret_cast<const char*>(data), size});
  try {
    const dl::ReferenceData ref = dl::read_reference_data(file.string());
    if (ref.entries.size() != ref.points.size() * ref.lights) dl::fuzz::broken("entries != points x lights");
    for (const dl::ReferenceEntry& e : ref.entries)
      if (!(e.m1 >= 0.0 && std::isfinite(e.m2) && e.m2 >= 0.0)) dl::fuzz::broken("a moment is negative or not finite");
  } catch (const dl::Error& e) {
    dl::fuzz::check_message(e);
  }
  return 0;
}
