// libFuzzer target: the .dlref reader (dl::read_reference_data, docs/alpha_fitting.md). What it
// returns must hold as many entries as its header promises, with the moments it vouches for, and
// (version 3) tree terms of the sizes and lanes a visibility fit indexes by.

#include "fuzz_support.h"

#include <directlight/reference_data.h>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = dl::fuzz::put_file("data.dlref", {reinterpret_cast<const char*>(data), size});
  try {
    const dl::ReferenceData ref = dl::read_reference_data(file.string());
    if (ref.entries.size() != ref.points.size() * ref.lights) dl::fuzz::broken("entries != points x lights");
    for (const dl::ReferenceEntry& e : ref.entries)
      if (!(e.m1 >= 0.0 && std::isfinite(e.m2) && e.m2 >= 0.0)) dl::fuzz::broken("a moment is negative or not finite");
    // Version 3's tree terms: the sizes a visibility fit indexes by, and lanes that exist.
    if (!ref.lane_of.empty()) {
      if (ref.lane_of.size() != ref.lights) dl::fuzz::broken("lane_of is not one per luminaire");
      if (ref.tree_terms.size() != ref.points.size() * (1 + ref.lanes())) dl::fuzz::broken("tree terms != points x (1 + lanes)");
      for (std::size_t l = 0; l < ref.lanes(); ++l)
        if (ref.lane_parent[l] >= static_cast<std::int32_t>(l)) dl::fuzz::broken("a lane's parent is not before it");
      for (std::int32_t lane : ref.lane_of)
        if (lane < -1 || lane >= static_cast<std::int32_t>(ref.lanes())) dl::fuzz::broken("a luminaire's lane does not exist");
    }
    for (const dl::ReferencePoint& p : ref.points)
      if (!std::isfinite(p.position.x) || !std::isfinite(p.position.y) || !std::isfinite(p.position.z))
        dl::fuzz::broken("a position is not finite");
  } catch (const dl::Error& e) {
    dl::fuzz::check_message(e);
  }
  return 0;
}
