// dlfit: fits the parameters of the `fitted` alpha strategy to reference data written by
// dlrender --reference-data (docs/alpha_fitting.md), or evaluates given parameters on it:
//   dlfit ref/scene.*.dlref -o params.json
//   dlfit held_out/*.dlref --evaluate params.json

#include "fit.h"
#include "visibility_fit.h"
#include "command_line.h"

#include <directlight/alpha_model.h>
#include <directlight/error.h>
#include <directlight/file_io.h>
#include <directlight/reference_data.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

namespace {

namespace fs = std::filesystem;
using dltools::check_output_file;
using dltools::fail;
using dltools::parse_number;

// Written whole or not at all (dl::write_file): a failure leaves no partial file.
void write_json(const fs::path& file, const nlohmann::json& j) {
  dltools::exit_if_interrupted("before writing " + file.string());
  try {
    dltools::make_output_folder(file);
    // Paths need not be UTF-8: replace what JSON cannot hold rather than throw.
    dl::write_file(file, j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  } catch (const std::exception& e) {
    fail(e.what());
  }
}

nlohmann::json parameters_json(const dl::AlphaModel& model) {
  nlohmann::json p = nlohmann::json::object();
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    p[std::string(dl::kParameterNames[k])] = model.theta[k];
  return p;
}

// What dlrender compares with its own flags before it renders with these parameters.
nlohmann::json settings_json(const std::optional<dl::ReferenceSettings>& s) {
  if (!s) return nullptr;
  return {{"mode", dl::to_string(s->mode)},
          {"triangle_sampling", dl::to_string(s->triangles)},
          {"sphere_sampling", dl::to_string(s->spheres)}};
}

// The same refusals for a fit and an evaluation: there must be something to weigh.
void check_evaluation(const dlfit::Evaluation& e) {
  if (e.records == 0) fail("no records");
  if (e.terms == 0) fail("nothing to fit: every luminaire's second moment is 0");
  if (!std::isfinite(e.objective))
    fail("the objective of these parameters is " + std::to_string(e.objective) + ", not a finite number");
}

// The grid as params.json holds it (load_alpha_model reads it back).
nlohmann::json visibility_json(const dl::VisibilityGrid& g) {
  nlohmann::json weights = nlohmann::json::array();
  for (float v : g.log_weight) weights.push_back(static_cast<double>(v));
  return {{"cells", {g.cells.x, g.cells.y, g.cells.z}},
          {"min", {g.lo.x, g.lo.y, g.lo.z}},
          {"max", {g.hi.x, g.hi.y, g.hi.z}},
          {"lanes", g.lanes},
          {"tree_leaf_size", g.tree_leaf_size},
          {"log_weights", weights}};
}

int run(int argc, char** argv) {
  CLI::App app{"Fits the `fitted` alpha strategy's parameters to dlrender --reference-data files "
               "(Ceres, Levenberg-Marquardt), or evaluates parameters on them.",
               "dlfit"};
  app.footer(
      "Examples:\n"
      "  dlfit ref/scene.*.dlref -o params.json\n"
      "  dlfit held_out/*.dlref --evaluate params.json\n"
      "  dlfit ref/scene.*.dlref --hold solid_angle -o params.json   (cheaper to render)\n"
      "  dlrender scene.json --alpha fitted:params.json -o out.exr");
  std::vector<std::string> files;
  std::string output, evaluate_file, max_iterations_text = "200", threads_text = "0", hold_text;
  std::string weighting_text = "absolute", family_text = "auto", grid_text = std::to_string(dlfit::kDefaultGridCells);
  std::string smoothness_text = "0.001", spp_text = std::to_string(dlfit::kDefaultSpp);
  bool quiet = false;
  app.add_option("data", files, "Reference data files (.dlref); their records are pooled")
      ->required()
      ->type_name("FILE");
  app.add_option("-o,--output", output,
                 "The parameters (params.json); with --evaluate, the evaluation (else stdout)")
      ->type_name("FILE");
  app.add_option("--max-iterations", max_iterations_text, "Levenberg-Marquardt iterations, 1 to 100000")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--threads", threads_text, "Threads, 0 to 1024 (0: all cores)")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--evaluate", evaluate_file,
                 "No fit: the objective and predicted variance of these parameters on the data")
      ->type_name("FILE");
  app.add_option("--hold", hold_text,
                 "Parameters to keep at their start, comma-separated (e.g. solid_angle,distance): "
                 "an exponent held at 0 is a feature the renderer need not compute")
      ->type_name("NAMES");
  app.add_option("--objective", weighting_text,
                 "absolute: the sum of second moments (image MSE); relative: each point's divided "
                 "by (its mean^2 + 0.01) (relMSE: dim points count as much as bright ones)")
      ->capture_default_str()
      ->type_name("NAME");
  app.add_option("--spp", spp_text,
                 "Samples per pixel of the renders the fit is for, 1 to 16777216: dlrender's Sobol "
                 "sampler stratifies the luminaire choice over them, so the fit weighs the choice's "
                 "variance by min(1, 3 / spp); 1 for --sampler independent")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--family", family_text,
                 "visibility: the light tree times a learned visibility per grid cell (O(log N) to "
                 "render; needs version 3 data); features: the six-feature softmax (O(N)); auto: "
                 "visibility if every file has positions, else features")
      ->capture_default_str()
      ->type_name("NAME");
  app.add_option("--grid", grid_text,
                 "--family visibility: cells along the longest axis of the data's box, 1 to 16 (the "
                 "other axes in proportion)")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--smoothness", smoothness_text,
                 "--family visibility: weight of the penalty on differences between neighbouring "
                 "cells' log-weights, 0 to 1e6")
      ->capture_default_str()
      ->type_name("FLOAT");
  app.add_flag("-q,--quiet", quiet, "Print nothing but errors");
  app.set_version_flag("--version", "dlfit 0.1.0");

  if (const auto status = dltools::parse_command_line(app, argc, argv)) return *status;

  // --- Everything the command line says is checked before any work ---
  dlfit::FitOptions options;
  options.max_iterations = parse_number("--max-iterations", max_iterations_text, 1, 100000);
  options.threads = parse_number("--threads", threads_text, 0, 1024);
  options.spp = parse_number("--spp", spp_text, 1, 1 << 24);
  if (app.count("--hold")) {
    std::size_t begin = 0;
    while (begin <= hold_text.size()) {
      const std::size_t end = std::min(hold_text.find(',', begin), hold_text.size());
      const std::string name = hold_text.substr(begin, end - begin);
      const auto* it = std::find(dl::kParameterNames.begin(), dl::kParameterNames.end(), name);
      if (it == dl::kParameterNames.end()) {
        std::string names;
        for (std::string_view n : dl::kParameterNames) names += (names.empty() ? "" : ", ") + std::string(n);
        fail("--hold: '" + name + "' is not a parameter (" + names + ")", 2);
      }
      options.hold[static_cast<std::size_t>(it - dl::kParameterNames.begin())] = true;
      begin = end + 1;
    }
  }
  if (weighting_text == "relative") {
    options.weighting = dlfit::Weighting::Relative;
  } else if (weighting_text != "absolute") {
    fail("--objective: '" + weighting_text + "' is not absolute or relative", 2);
  }
  if (family_text != "auto" && family_text != "visibility" && family_text != "features")
    fail("--family: '" + family_text + "' is not auto, visibility or features", 2);
  dlfit::VisibilityFitOptions visibility_options;
  visibility_options.grid = parse_number("--grid", grid_text, 1, dl::kMaxGridCells);
  {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(smoothness_text.c_str(), &end);
    if (smoothness_text.empty() || end != smoothness_text.c_str() + smoothness_text.size() || errno != 0 ||
        !(v >= 0.0 && v <= 1e6))
      fail("--smoothness: '" + dl::excerpt(smoothness_text) + "' is not a number from 0 to 1e6", 2);
    visibility_options.smoothness = v;
  }
  visibility_options.max_iterations = options.max_iterations;
  visibility_options.threads = options.threads;
  visibility_options.weighting = options.weighting;
  visibility_options.spp = options.spp;
  if (family_text == "visibility" && app.count("--hold"))
    fail("--hold: only with --family features (the visibility family has no such parameters)", 2);
  if (family_text == "features" && (app.count("--grid") || app.count("--smoothness")))
    fail(std::string(app.count("--grid") ? "--grid" : "--smoothness") + ": only with --family visibility", 2);
  const bool evaluating = app.count("--evaluate") > 0;
  if (evaluating && (app.count("--family") || app.count("--grid") || app.count("--smoothness")))
    fail("--family, --grid, --smoothness: only for a fit (--evaluate reads the family from its file)", 2);
  if (evaluating && app.count("--hold")) fail("--hold: only for a fit, not with --evaluate", 2);
  if (evaluating && evaluate_file.empty()) fail("--evaluate: no parameters file given", 2);
  if (app.count("-o") && output.empty()) fail("-o: no output file given", 2);
  if (!evaluating && output.empty())
    fail("-o,--output is required: where to write the fitted parameters (or --evaluate PARAMS.json)", 2);
  if (!output.empty()) {
    std::error_code ec;
    if (fs::is_directory(output, ec)) fail("-o: " + output + " is a folder", 2);
    check_output_file("-o", output);
    if (evaluating && fs::equivalent(evaluate_file, output, ec))
      fail("-o: " + output + " is the --evaluate parameters file; it would be overwritten", 2);
    for (const std::string& f : files)
      if (fs::equivalent(f, output, ec))
        fail("-o: " + output + " is also a DATA file; it would be overwritten", 2);
  }

  dl::AlphaModel evaluated;
  if (evaluating) {
    try {
      (void)dl::read_file(evaluate_file);  // a regular file, before it is opened (not a FIFO)
      evaluated = dl::load_alpha_model(evaluate_file);
    } catch (const dl::Error& e) {
      fail(std::string("--evaluate: ") + e.what());
    }
  }

  // --- The data, pooled ---
  std::vector<dl::ReferenceData> data;
  data.reserve(files.size());
  std::uintmax_t bytes = 0;
  std::uint32_t lights = 0;
  // The settings the data was gathered with: the files must agree (unrecorded ones aside).
  std::optional<dl::ReferenceSettings> gathered_with;
  std::string gathered_by;
  // Where the data comes from: each scene (its hash) and its luminaire count, once; what
  // dlrender checks a fit against.
  nlohmann::json scenes = nlohmann::json::array();
  for (const std::string& f : files) {
    dltools::exit_if_interrupted("while reading " + f);
    try {
      data.push_back(dl::read_reference_data(f));
    } catch (const dl::Error& e) {
      fail(e.what());
    }
    std::error_code ec;
    const std::uintmax_t size = fs::file_size(f, ec);
    if (!ec) bytes += size;
    lights = std::max(lights, data.back().lights);
    const nlohmann::json scene = {{"hash", data.back().scene_hash}, {"lights", data.back().lights}};
    if (!data.back().scene_hash.empty() && std::find(scenes.begin(), scenes.end(), scene) == scenes.end())
      scenes.push_back(scene);
    if (const auto& s = data.back().settings) {
      if (gathered_with && !(*gathered_with == *s))
        fail(f + ": gathered with " + dl::to_string(*s) + ", but " + gathered_by + " with " +
             dl::to_string(*gathered_with) + ": a fit is for one mode and one pair of densities");
      gathered_with = s;
      gathered_by = f;
    }
  }

  // auto: visibility where every file can carry it (and --hold, which only features have, is not given).
  bool visibility = family_text == "visibility";
  if (family_text == "auto") {
    visibility = !app.count("--hold");
    for (const dl::ReferenceData& d : data) visibility &= dlfit::visibility_unusable(d).empty();
  }
  if (visibility || (evaluating && evaluated.visibility)) {
    for (std::size_t k = 0; k < data.size(); ++k) {
      const std::string why = dlfit::visibility_unusable(data[k]);
      if (!why.empty()) fail(files[k] + ": " + why);
      if (!dlfit::same_tree(data[k], data[0]))
        fail(files[k] + ": another light tree than " + files[0] + "'s (another scene or tree leaf size)");
    }
  }

  if (evaluating) {
    dlfit::Evaluation e;
    try {
      e = evaluated.visibility ? dlfit::evaluate_visibility(data, *evaluated.visibility, options.weighting, options.spp)
                               : dlfit::evaluate(data, evaluated, options.weighting, options.spp);
    } catch (const dl::Error& error) {
      fail("--evaluate: " + evaluate_file + ": " + error.what());
    }
    check_evaluation(e);
    const nlohmann::json j = {{"objective", e.objective},
                              {"objective_weighting", weighting_text},
                              {"objective_spp", options.spp},
                              {"predicted_variance", e.predicted_variance},
                              {"records", e.records},
                              {"fitted_records", e.fitted_records},
                              {"terms", e.terms},
                              {"parameters_file", evaluate_file},
                              {"files", files}};
    if (output.empty()) {
      std::printf("%s\n", j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace).c_str());
      if (std::fflush(stdout) != 0) fail(std::string("cannot write to standard output: ") + std::strerror(errno));
    } else {
      write_json(output, j);
      if (!quiet) std::fprintf(stderr, "dlfit: wrote %s\n", output.c_str());
    }
    return 0;
  }

  const nlohmann::json data_json = {{"files", files},
                                    {"bytes", bytes},
                                    {"lights", lights},
                                    {"scenes", scenes},
                                    {"gathered_with", settings_json(gathered_with)}};

  // --- The fit: tree x visibility ---
  if (visibility) {
    dlfit::VisibilityFitResult v;
    visibility_options.stop = [] { return dltools::interrupted != 0; };
    try {
      v = dlfit::fit_visibility(data, visibility_options);
    } catch (const dl::Error& e) {
      dltools::exit_if_interrupted("during the fit");
      fail(e.what());
    }
    nlohmann::json d = data_json;
    d["records"] = v.before.records;
    d["fitted_records"] = v.before.fitted_records;
    d["terms"] = v.before.terms;
    d["dropped_terms"] = v.dropped_terms;
    const nlohmann::json j = {
        {"format", "directlight-alpha-model"},
        {"version", 2},
        {"family", dlfit::visibility_formula()},
        {"visibility", visibility_json(v.grid)},
        {"objective_weighting", weighting_text},
        {"objective_spp", options.spp},
        {"objective_before", v.before.objective},
        {"objective_after", v.after.objective},
        {"predicted_variance_before", v.before.predicted_variance},
        {"predicted_variance_after", v.after.predicted_variance},
        {"grid", visibility_options.grid},
        {"smoothness", visibility_options.smoothness},
        {"data", d},
        {"solver",
         {{"summary", v.summary},
          {"termination", v.termination},
          {"message", v.message},
          {"iterations", v.iterations},
          {"seconds", v.seconds},
          {"initial_cost", v.initial_cost},
          {"final_cost", v.final_cost},
          {"cost_scale", v.cost_scale},
          {"successful", v.successful}}}};
    write_json(output, j);
    if (!quiet) {
      std::fprintf(stderr, "dlfit: %zu file(s), %zu records (%zu with light), %zu terms, up to %u luminaires\n",
                   files.size(), v.before.records, v.before.fitted_records, v.before.terms, lights);
      std::fprintf(stderr,
                   "dlfit: tree x visibility, %dx%dx%d cells x %d weights: objective %.4g -> %.4g (%.3fx the "
                   "tree's), %d iterations, %.2f s, %s\n",
                   v.grid.cells.x, v.grid.cells.y, v.grid.cells.z, v.grid.weights(), v.before.objective,
                   v.after.objective, v.after.objective / v.before.objective, v.iterations, v.seconds,
                   v.termination.c_str());
      std::fprintf(stderr, "dlfit: wrote %s\n", output.c_str());
    }
    return 0;
  }

  // --- The fit: the six-feature family ---
  dlfit::FitResult r;
  options.stop = [] { return dltools::interrupted != 0; };
  try {
    r = dlfit::fit(data, options);
  } catch (const dl::Error& e) {
    dltools::exit_if_interrupted("during the fit");
    fail(e.what());
  }
  nlohmann::json held = nlohmann::json::array();
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    if (r.held[k]) held.push_back(std::string(dl::kParameterNames[k]));
  // Fitted parameters that ended on a bound: the family may be too narrow for the data there.
  auto on_bound = [&](std::size_t k) {
    const double v = r.model.theta[k];
    if (r.held[k]) return false;
    if (k == dl::kParameterFloor) return v <= dl::kMinFloor * (1 + 1e-9) || v >= 1.0 - 1e-9;
    const double bound = k == dl::kParameterSun ? dl::kMaxSunBias : dl::kMaxExponent;
    return std::abs(v) >= bound * (1 - 1e-9);
  };
  nlohmann::json at_bound = nlohmann::json::array();
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    if (on_bound(k)) at_bound.push_back(std::string(dl::kParameterNames[k]));
  const nlohmann::json j = {
      {"format", "directlight-alpha-model"},
      {"version", 1},
      {"family", dlfit::family_formula()},
      {"parameters", parameters_json(r.model)},
      {"objective_weighting", weighting_text},
      {"objective_spp", options.spp},
      {"objective_before", r.before.objective},
      {"objective_after", r.after.objective},
      {"predicted_variance_before", r.before.predicted_variance},
      {"predicted_variance_after", r.after.predicted_variance},
      {"objective_uniform", r.objective_uniform},
      {"data",
       {{"files", files},
        {"records", r.before.records},
        {"fitted_records", r.before.fitted_records},
        {"terms", r.before.terms},
        {"bytes", bytes},
        {"lights", lights},
        {"scenes", scenes},
        {"gathered_with", settings_json(gathered_with)}}},
      {"solver",
       {{"summary", r.summary},
        {"termination", r.termination},
        {"message", r.message},
        {"iterations", r.iterations},
        {"seconds", r.seconds},
        {"initial_cost", r.initial_cost},
        {"final_cost", r.final_cost},
        {"cost_scale", r.cost_scale},
        {"held_constant", held},
        {"at_bound", at_bound},
        {"successful", r.successful}}}};
  write_json(output, j);

  if (!quiet) {
    std::fprintf(stderr, "dlfit: %zu file(s), %zu records (%zu with light), %zu terms, up to %u luminaires\n",
                 files.size(), r.before.records, r.before.fitted_records, r.before.terms, lights);
    std::fprintf(stderr,
                 "dlfit: objective %.4g -> %.4g (%.3fx the start's, %.3fx uniform's), %d iterations, "
                 "%.2f s, %s\n",
                 r.before.objective, r.after.objective, r.after.objective / r.before.objective,
                 r.after.objective / r.objective_uniform, r.iterations, r.seconds, r.termination.c_str());
    std::string line;
    for (std::size_t k = 0; k < dl::kParameterCount; ++k) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%s%s %.4g%s", k ? ", " : "", std::string(dl::kParameterNames[k]).c_str(),
                    r.model.theta[k], r.held[k] ? " (held)" : on_bound(k) ? " (at its bound)" : "");
      line += buf;
    }
    std::fprintf(stderr, "dlfit: %s\n", line.c_str());
    std::fprintf(stderr, "dlfit: wrote %s\n", output.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  dltools::program = "dlfit";
  dltools::catch_interrupts();
  return dltools::run_main([&] { return run(argc, argv); });
}
