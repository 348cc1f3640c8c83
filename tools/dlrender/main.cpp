// dlrender: renders the direct lighting of a scene, one frame or a frame range, pbrt/Mitsuba
// style on the command line and farm-friendly in its output:
//   dlrender scenes/cornell2.json --spp 64 -o out/cornell2.exr
//   dlrender scenes/cornell2_anim.json --frames 1-24x2 -o out/anim.####.exr

#include "frame_range.h"
#include "command_line.h"

#include <directlight/directlight.h>
#include <directlight/file_io.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <variant>

namespace {

namespace fs = std::filesystem;
using dltools::check_output_file;
using dltools::fail;
using dltools::parse_number;

// A strategy name: the library's factory lists the valid names in its error.
template <typename Parse>
auto strategy(const char* flag, const std::string& name, Parse parse) {
  try {
    return parse(name);
  } catch (const dl::Error& e) {
    fail(std::string(flag) + ": " + e.what(), 2);
  }
}

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1fs", s);
  return buf;
}

// An output pattern's frame number must have a sane width before anything is expanded.
void check_pattern(const char* flag, const std::string& pattern) {
  try {
    dlrender::check_frame_pattern(pattern);
  } catch (const std::invalid_argument& e) {
    fail(std::string(flag) + ": " + e.what(), 2);
  }
}

int run(int argc, char** argv) {
  CLI::App app{"Renders the direct lighting of a libdirectlight scene (Shirley & Wang 1991).",
               "dlrender"};
  app.footer(
      "Examples:\n"
      "  dlrender scenes/cornell2.json --spp 64 -o out/cornell2.exr\n"
      "  dlrender scenes/cornell2_anim.json --frames 1-24x2 -o out/anim.####.png --exposure 1\n"
      "  dlrender scenes/cornell32.json --mode per-light --variance-out out/var.exr -o out/c32.exr\n"
      "  dlrender scenes/cornell32.json --reference-data out/c32.dlref   (then: dlfit out/c32.dlref -o params.json)\n"
      "  dlrender scenes/cornell32.json --alpha fitted:params.json -o out/c32.exr");
  std::string scene_file, output;
  std::string spp_text = "16", seed_text = "0", threads_text = "0", frame_text, frames_text;
  std::string fps_text = "24", resolution_text, exposure_text = "0";
  std::string triangle_sampling = "auto", sphere_sampling = "solid-angle";
  std::string sampler = "sobol", mode = "auto", alpha = "tree", shadow_rays_text = "1", tree_leaf_size_text = "1";
  std::string sun_rays_text = "4";
  std::string variance_out, stats_json, ocio_config, display, view;
  std::string reference_out, reference_pixels_text = "4096", reference_samples_text = "64";
  bool no_guard = false, mis = false, quiet = false, half = false, skip_existing = false, no_emitted = false;

  app.add_option("scene", scene_file, "Scene file (.json, .obj, .gltf, .glb)")
      ->required()
      ->type_name("FILE");
  app.add_option("-o,--output", output,
                 "Output image: .exr (scene-linear float) or .png/.jpg/.tif (display-referred "
                 "through OCIO); with --frames, a pattern like out/shot.####.exr or %04d")
      ->type_name("FILE");
  app.add_option("--spp", spp_text, "Samples (viewing rays) per pixel, 1 to 16777216")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--seed", seed_text, "Seed (0 to 2^64-1): the same seed gives the same image")
      ->capture_default_str()
      ->type_name("UINT64");
  app.add_option("--sampler", sampler,
                 "Sample numbers: sobol (Owen-scrambled Sobol points: stratified in every 1D and "
                 "2D dimension) or independent (PCG32)")
      ->capture_default_str()
      ->type_name("NAME");
  app.add_option("--threads", threads_text, "Render threads, 0 to 1024 (0: all cores)")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--frame", frame_text, "One animation frame (fractional frames interpolate)")
      ->type_name("FLOAT");
  app.add_option("--frames", frames_text, "Frame range: 1-48, 1-48x4 or 1,5,10-20")
      ->type_name("RANGE");
  app.add_option("--fps", fps_text, "Frames per second, for glTF animation time")
      ->capture_default_str()
      ->type_name("FLOAT");
  app.add_option("--resolution", resolution_text, "Image size WxH (overrides the scene's), each 1 to 16384")
      ->type_name("WxH");
  app.add_option("--mode", mode,
                 "Estimator: per-light, union, sun+union, or auto (sun+union if the scene has a "
                 "sun; else, with --alpha tree, per-light up to 32 luminaires and union beyond)")
      ->capture_default_str()
      ->type_name("NAME");
  app.add_option("--alpha", alpha,
                 "Luminaire selection for the union: uniform, power, estimate, center, tree (a "
                 "light tree, O(log N): for many luminaires), or fitted:PARAMS.json (dlfit's "
                 "parameters)")
      ->capture_default_str()
      ->type_name("NAME");
  app.add_option("--tree-leaf-size", tree_leaf_size_text,
                 "--alpha tree: luminaires per cluster chosen by the paper's estimate, 1 to 64")
      ->capture_default_str()
      ->type_name("INT");
  app.add_flag("--no-false-zero-guard", no_guard,
               "Let alpha be 0 for luminaires that can contribute (biased: shows Figure 10)");
  app.add_flag("--mis", mis,
               "Multiple importance sampling: one BSDF sample beside each light sample (power "
               "heuristic)");
  app.add_flag("--no-emitted", no_emitted,
               "Leave out luminaires seen directly: reflected direct light only (what alpha changes)");
  app.add_option("--shadow-rays", shadow_rays_text, "Shadow rays per viewing ray, 1 to 1024")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--sun-rays", sun_rays_text,
                 "sun+union: the sun's shadow rays per viewing ray, 1 to 64, their points one stratified "
                 "set (1: its point stratified with the pixel jitter)")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--triangle-sampling", triangle_sampling,
                 "Density on triangular luminaires: area, unit-triangle, spherical, or auto (spherical "
                 "within 3 edge lengths of the triangle, area beyond)")
      ->capture_default_str()
      ->type_name("NAME");
  app.add_option("--sphere-sampling", sphere_sampling,
                 "Density on spherical luminaires: area, visible, solid-angle")
      ->capture_default_str()
      ->type_name("NAME");
  app.add_flag("--half", half, "EXR: half floats instead of float");
  app.add_option("--exposure", exposure_text, "Display images: exposure in stops")
      ->capture_default_str()
      ->type_name("FLOAT");
  app.add_option("--ocio-config", ocio_config, "OCIO config for display images (default: $OCIO, "
                                                "else the built-in sRGB config)")
      ->type_name("FILE");
  app.add_option("--display", display, "OCIO display (default: the config's)")
      ->type_name("NAME");
  app.add_option("--view", view, "OCIO view (default: the display's)")
      ->type_name("NAME");
  app.add_option("--variance-out", variance_out,
                 "Also write each pixel's variance of the mean to this .exr (a pattern with --frames)")
      ->type_name("FILE");
  app.add_option("--reference-data", reference_out,
                 "Write per-luminaire reference data for dlfit to this .dlref file (a pattern with "
                 "--frames); -o is then optional")
      ->type_name("FILE");
  app.add_option("--reference-pixels", reference_pixels_text,
                 "Reference data: random pixels (shading points) per frame, 1 to 16777216")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--reference-samples", reference_samples_text,
                 "Reference data: samples of each luminaire's estimator per pixel, 1 to 1048576")
      ->capture_default_str()
      ->type_name("INT");
  app.add_option("--stats-json", stats_json,
                 "Write each frame's figures (time, rays, rays per second) to this JSON file")
      ->type_name("FILE");
  app.add_flag("--skip-existing", skip_existing,
               "Skip frames whose output exists and reads back as a complete image");
  app.add_flag("-q,--quiet", quiet, "Print nothing but errors");
  app.set_version_flag("--version", "dlrender 0.1.0");

  if (const auto status = dltools::parse_command_line(app, argc, argv)) return *status;

  // --- Everything the command line says is checked before any work ---
  check_pattern("-o", output);
  check_pattern("--variance-out", variance_out);
  check_pattern("--reference-data", reference_out);
  // The one value the render, the metadata and --stats-json are all made from.
  dl::RenderSettings settings;
  dl::RenderOptions& options = settings.render;
  settings.alpha_text = alpha;
  options.spp = parse_number("--spp", spp_text, 1, 1 << 24);
  options.seed = parse_number<std::uint64_t>("--seed", seed_text, 0,
                                             std::numeric_limits<std::uint64_t>::max());
  options.threads = parse_number("--threads", threads_text, 0, 1024);
  const double fps = parse_number("--fps", fps_text, 1e-3, 1e6);
  const float exposure = parse_number("--exposure", exposure_text, -64.0f, 64.0f);
  dl::SamplingOptions& sampling = options.estimator.densities;
  sampling.triangles = strategy("--triangle-sampling", triangle_sampling, dl::parse_triangle_sampling);
  sampling.spheres = strategy("--sphere-sampling", sphere_sampling, dl::parse_sphere_sampling);
  options.sampler = strategy("--sampler", sampler, dl::parse_sampler_type);
  dl::EstimatorOptions& estimator = options.estimator;
  estimator.mode = strategy("--mode", mode, dl::parse_estimator_mode);
  const std::string fitted_prefix = "fitted:";
  if (alpha == fitted_prefix) fail("--alpha: 'fitted:' names no parameters file (fitted:params.json)", 2);
  // The scenes a fit's data came from (dlfit's data.scenes: hash, luminaires); none recorded:
  // nothing to check.
  std::vector<std::pair<std::string, std::uint64_t>> fit_scenes;
  const std::string params = alpha.starts_with(fitted_prefix) ? alpha.substr(fitted_prefix.size()) : "";
  if (alpha.starts_with(fitted_prefix)) {
    estimator.alpha = dl::AlphaStrategy::Fitted;
    std::string params_text;
    try {
      params_text = dl::read_file(params);  // a regular file, before it is opened (not a FIFO)
      estimator.model = dl::load_alpha_model(params);
    } catch (const dl::Error& e) {
      fail(std::string("--alpha: ") + e.what(), 2);
    }
    // Parameters fitted to data of another mode or other densities are still unbiased, only
    // not fitted to this render: say so once.
    try {
      const auto j = nlohmann::json::parse(params_text, nullptr, false);
      const auto* g = j.is_object() && j.contains("data") && j["data"].is_object() &&
                              j["data"].contains("gathered_with") && j["data"]["gathered_with"].is_object()
                          ? &j["data"]["gathered_with"]
                          : nullptr;
      std::string here_mode(dl::to_string(estimator.mode));
      // The scene is not loaded yet: `auto` is taken to be whichever union mode the fit had.
      if (g && estimator.mode == dl::EstimatorMode::Auto &&
          (g->value("mode", "?") == "union" || g->value("mode", "?") == "sun+union"))
        here_mode = g->value("mode", "?");
      const std::string here = here_mode + ", " + std::string(dl::to_string(sampling.triangles)) +
                               ", " + std::string(dl::to_string(sampling.spheres));
      if (j.is_object() && j.contains("data") && j["data"].is_object() && j["data"].contains("scenes") &&
          j["data"]["scenes"].is_array())
        for (const auto& s : j["data"]["scenes"])
          if (s.is_object() && s.value("hash", "") != "" && s.contains("lights") && s["lights"].is_number_unsigned())
            fit_scenes.emplace_back(s.value("hash", ""), s["lights"].get<std::uint64_t>());
      if (g && !quiet) {
        const std::string there = g->value("mode", "?") + ", " + g->value("triangle_sampling", "?") +
                                  ", " + g->value("sphere_sampling", "?");
        if (there != here)
          std::fprintf(stderr,
                       "dlrender: warning: --alpha: %s was fitted to data gathered with %s; this "
                       "render uses %s\n",
                       params.c_str(), there.c_str(), here.c_str());
      }
    } catch (const std::exception&) {
      // load_alpha_model has read the file; a "data" object it does not need may be anything
    }
  } else {
    estimator.alpha = strategy("--alpha", alpha, dl::parse_alpha_strategy);
    if (estimator.alpha == dl::AlphaStrategy::Fitted)
      fail("--alpha: 'fitted' needs its parameters file: --alpha fitted:params.json", 2);
  }
  estimator.tree_leaf_size = parse_number("--tree-leaf-size", tree_leaf_size_text, 1, 64);
  if (app.count("--tree-leaf-size") && estimator.alpha != dl::AlphaStrategy::Tree)
    fail("--tree-leaf-size: only with --alpha tree (--alpha is " + alpha + ")", 2);
  estimator.false_zero_guard = !no_guard;
  estimator.mis = mis;
  options.emitted = !no_emitted;
  estimator.shadow_rays = parse_number("--shadow-rays", shadow_rays_text, 1, 1024);
  estimator.sun_rays = parse_number("--sun-rays", sun_rays_text, 1, dl::kMaxSunRays);
  if (app.count("--sun-rays") && estimator.mode != dl::EstimatorMode::Auto &&
      estimator.mode != dl::EstimatorMode::SunPlusUnion)
    fail("--sun-rays: only with --mode sun+union or auto (--mode is " + mode + ")", 2);

  std::optional<glm::ivec2> resolution;
  if (app.count("--resolution")) {
    const auto x = resolution_text.find('x');
    if (x == std::string::npos) fail("--resolution: '" + resolution_text + "' is not WxH", 2);
    const int w = parse_number("--resolution", resolution_text.substr(0, x), 1, 16384);
    const int h = parse_number("--resolution", resolution_text.substr(x + 1), 1, 16384);
    resolution = glm::ivec2(w, h);
  }
  // Given flags are checked even when empty: --frames "" is an error, not "no range".
  const bool one_frame = app.count("--frame") > 0, range = app.count("--frames") > 0;
  if (one_frame && range) fail("--frame and --frames exclude each other", 2);
  std::vector<double> frames;
  if (range) {
    try {
      for (int f : dlrender::parse_frame_range(frames_text)) frames.push_back(f);
    } catch (const std::invalid_argument& e) {
      fail(std::string("--frames: ") + e.what(), 2);
    }
  } else if (one_frame) {
    frames.push_back(parse_number("--frame", frame_text, -1e9, 1e9));
  }
  if (output.empty() && reference_out.empty())
    fail("-o,--output is required: the output image (or --reference-data alone)", 2);
  dl::ReferenceOptions reference;
  reference.pixels = parse_number("--reference-pixels", reference_pixels_text, 1, 1 << 24);
  reference.samples = parse_number("--reference-samples", reference_samples_text, 1, 1 << 20);
  const bool pattern = dlrender::has_frame_placeholder(output);
  if (!output.empty() && frames.size() > 1 && !pattern)
    fail("-o: '" + output + "' has no frame number (####) for the " + std::to_string(frames.size()) +
         " frames of --frames " + frames_text, 2);
  if (!reference_out.empty()) {
    if (fs::path(reference_out).extension() != ".dlref")
      fail("--reference-data: " + reference_out + ": reference data is written as .dlref", 2);
    if (frames.size() > 1 && !dlrender::has_frame_placeholder(reference_out))
      fail("--reference-data: '" + reference_out + "' has no frame number (####) for a frame range", 2);
    check_output_file("--reference-data", dlrender::expand_frame_pattern(reference_out, 0),
                      dlrender::has_frame_placeholder(reference_out));
  }
  if (!variance_out.empty()) {
    if (output.empty()) fail("--variance-out: only with an image (-o)", 2);
    if (fs::path(variance_out).extension() != ".exr")
      fail("--variance-out: " + variance_out + ": the variance is written as .exr", 2);
    if (frames.size() > 1 && !dlrender::has_frame_placeholder(variance_out))
      fail("--variance-out: '" + variance_out + "' has no frame number (####) for a frame range", 2);
  }
  if (!output.empty()) {
    if (!dl::is_supported_image(output))
      fail("-o: " + output + ": unknown image extension (expected .exr, .png, .jpg or .tif)", 2);
    check_output_file("-o", dlrender::expand_frame_pattern(output, 0),
                      dlrender::has_frame_placeholder(output));
    try {
      dl::load_image_writer(output);
    } catch (const dl::Error& e) {
      fail("-o: " + output + ": " + e.what());  // the installation, not the command line: 1
    }
  }
  if (!variance_out.empty()) check_output_file("--variance-out", dlrender::expand_frame_pattern(variance_out, 0),
                      dlrender::has_frame_placeholder(variance_out));
  // The figures are written after the last frame: a path that cannot take them fails now.
  if (app.count("--stats-json")) {
    if (stats_json.empty()) fail("--stats-json: no file given", 2);
    check_output_file("--stats-json", stats_json);
  }

  std::optional<dl::DisplayTransform> display_transform;
  if ((!output.empty() && dl::is_display_image(output)) || !ocio_config.empty() || !display.empty() ||
      !view.empty()) {
    try {
      display_transform.emplace(ocio_config, display, view);
    } catch (const dl::Error& e) {
      // Name what the user gave: the config's flag, $OCIO, or else the display/view flags.
      const char* source = !ocio_config.empty()          ? "--ocio-config"
                           : std::getenv("OCIO") != nullptr ? "$OCIO"
                           : !view.empty()                 ? "--view"
                                                           : "--display";
      fail(std::string(source) + ": " + e.what(), 2);
    }
    if (!quiet && !output.empty() && dl::is_display_image(output))
      std::fprintf(stderr, "dlrender: display images through %s: display '%s', view '%s'%s\n",
                   display_transform->is_builtin() ? "the built-in OCIO config"
                                                   : ("OCIO config " + display_transform->config_name()).c_str(),
                   display_transform->display().c_str(), display_transform->view().c_str(),
                   display_transform->is_builtin() ? " (set $OCIO or --ocio-config for another)" : "");
  }

  // --- The scene, once; each frame evaluates its animation ---
  dl::SceneDescription description;
  try {
    description = dl::load_scene(scene_file);
  } catch (const std::exception& e) {  // dl::Error, or the file system's (a symlink loop)
    fail(dltools::describe(e));
  }
  dltools::exit_if_interrupted("while loading " + scene_file);
  if (!quiet)
    for (const auto& w : description.warnings) std::fprintf(stderr, "dlrender: warning: %s\n", w.c_str());
  // A fit from another scene is still unbiased here, only not fitted to it: a word. One whose
  // luminaire count differs is refused at the first frame (its features mean other luminaires).
  if (!fit_scenes.empty() && !quiet &&
      std::none_of(fit_scenes.begin(), fit_scenes.end(),
                   [&](const auto& s) { return s.first == description.source_hash; }))
    std::fprintf(stderr,
                 "dlrender: warning: --alpha: %s was fitted to data of another scene (scene hash %s, "
                 "not %s's %s)\n",
                 dl::excerpt(params, 240).c_str(), dl::excerpt(fit_scenes.front().first).c_str(),
                 dl::excerpt(scene_file, 240).c_str(), description.source_hash.c_str());
  // The tree is the default; asked for by name on a scene with nothing to build it over, it is
  // a mistake worth a word (a sun alone needs no tree).
  if ((app.count("--alpha") || app.count("--tree-leaf-size")) &&
      estimator.alpha == dl::AlphaStrategy::Tree && estimator.mode != dl::EstimatorMode::PerLight) {
    const bool any = std::any_of(description.meshes.begin(), description.meshes.end(),
                                 [](const dl::TriangleMesh& m) {
                                   return m.emission.is_emissive() && !m.indices.empty();
                                 }) ||
                     std::any_of(description.spheres.begin(), description.spheres.end(),
                                 [](const dl::Sphere& s) { return s.emission.is_emissive(); });
    if (!any)
      fail("--alpha tree: " + scene_file +
               " has no emissive triangles or spheres to build a light tree over", 2);
  }
  if (frames.empty()) {
    try {
      frames.push_back(dl::frame_range(description, fps).first);
    } catch (const dl::Error& e) {
      fail(e.what());
    }
  }

  std::string command_line;
  for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + std::string(argv[i]);
  nlohmann::json stats_all = nlohmann::json::array();
  int rendered = 0, skipped = 0, failed = 0;
  const auto run_start = std::chrono::steady_clock::now();

  // A frame's files are all there and whole: what --skip-existing skips.
  auto complete = [](const std::string& image, const std::string& reference_file) {
    if (!image.empty() && !dl::is_complete_image(image)) return false;
    if (!reference_file.empty()) {
      try {
        dl::read_reference_data(reference_file);
      } catch (const dl::Error&) {
        return false;
      }
    }
    return true;
  };

  auto frame_words = [](const char* where, double frame) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s frame %g", where, frame);
    return std::string(buf);
  };
  for (const double frame : frames) {
    dltools::exit_if_interrupted(frame_words("before", frame));
    const int frame_number = static_cast<int>(std::floor(frame));
    auto expand = [&](const std::string& p) {
      return p.empty() || !dlrender::has_frame_placeholder(p) ? p : dlrender::expand_frame_pattern(p, frame_number);
    };
    // Anything a frame throws fails that frame alone: one line, and the next frame is rendered.
    try {
      const std::string file = expand(output), reference_file = expand(reference_out);
      if (skip_existing && complete(file, reference_file)) {
        ++skipped;
        if (!quiet)
          std::fprintf(stderr, "dlrender: frame %g: %s exists, skipped\n", frame,
                       (file.empty() ? reference_file : file).c_str());
        continue;
      }
      dl::SceneDescription at = dl::at_frame(description, frame, fps);
      if (resolution) at.camera.resolution = *resolution;
      const dl::Scene scene(at);
      if (!fit_scenes.empty() &&
          std::none_of(fit_scenes.begin(), fit_scenes.end(),
                       [&](const auto& s) { return s.second == scene.lights().size(); }))
        fail("--alpha: " + dl::excerpt(params, 240) + " was fitted to a scene of " +
                 std::to_string(fit_scenes.front().second) + " luminaires; " +
                 dl::excerpt(scene_file, 240) + " has " + std::to_string(scene.lights().size()) +
                 " " + frame_words("at", frame),
             2);
      // `auto` becomes sun+union or union by the scene's luminaires; the "wrote" line says which.
      const std::string mode_name(dl::to_string(dl::resolve_mode(estimator.mode, scene.lights(), estimator.alpha)));
      const auto named_settings = dl::settings(settings, scene.lights());
      // A line every 2 s of a long frame; the "wrote" line closes every phase.
      auto progress_lines = [&](const char* what, double total) {
        const auto start = std::chrono::steady_clock::now();
        return [=, last = start](double done) mutable {
          // A signal abandons the frame here, between rows: nothing is written for it.
          dltools::throw_if_interrupted();
          const auto now = std::chrono::steady_clock::now();
          if (quiet || done >= 1.0 || now - last < std::chrono::seconds(2)) return;
          last = now;
          const double elapsed = std::chrono::duration<double>(now - start).count();
          const double eta = done > 0 ? elapsed * (1.0 - done) / done : 0.0;
          std::fprintf(stderr, "dlrender: frame %g: %5.1f%% %.3g %s/s elapsed %s eta %s\n", frame,
                       100.0 * done, total * done / std::max(elapsed, 1e-9), what,
                       seconds_text(elapsed).c_str(), seconds_text(eta).c_str());
        };
      };
      nlohmann::json frame_stats = {{"frame", frame}};

      if (!file.empty()) {
        options.progress = progress_lines(
            "samples", double(at.camera.resolution.x) * at.camera.resolution.y * options.spp);
        dl::RenderStats stats;
        const dl::Film film = dl::render(scene, options, &stats);

        dl::ImageMetadata meta;
        for (const auto& [name, value] : named_settings) {
          if (const int* i = std::get_if<int>(&value))
            meta.ints.emplace_back("dl:" + name, *i);
          else
            meta.strings.emplace_back("dl:" + name, std::get<std::string>(value));
        }
        meta.strings.insert(meta.strings.end(), {{"dl:scene", scene_file},
                                                 {"dl:sceneHash", description.source_hash},
                                                 {"dl:commandLine", command_line}});
        meta.floats = {{"dl:frame", static_cast<float>(frame)},
                       {"dl:renderTimeSeconds", static_cast<float>(stats.seconds)}};
        dl::ImageOptions image;
        image.half = half;
        image.exposure = exposure;
        image.display = display_transform ? &*display_transform : nullptr;
        dltools::make_output_folder(file);
        dl::write_image(file, film, meta, image);
        if (!variance_out.empty()) {
          dl::Film variance = film;
          variance.mean = film.mean_variance;
          meta.strings.emplace_back("dl:content", "variance of the pixel mean");
          const std::string variance_file = expand(variance_out);
          dltools::make_output_folder(variance_file);
          dl::write_image(variance_file, variance, meta, {.half = half});
        }
        const double rays = static_cast<double>(stats.camera_rays + stats.shadow_rays);
        for (const auto& [name, value] : named_settings)
          std::visit([&, &key = name](const auto& v) { frame_stats[key] = v; }, value);
        frame_stats.update({{"output", file},
                            {"width", film.width},
                            {"height", film.height},
                            {"render_seconds", stats.seconds},
                            {"camera_rays", stats.camera_rays},
                            {"shadow_rays", stats.shadow_rays},
                            {"rays_per_second", rays / std::max(stats.seconds, 1e-9)}});
        if (!quiet)
          std::fprintf(stderr,
                       "dlrender: wrote %s: %dx%d, %d spp, %s%s, %.2f s, %.3g rays (%.3g rays/s)\n",
                       file.c_str(), film.width, film.height, options.spp, mode_name.c_str(),
                       estimator.mode == dl::EstimatorMode::Auto ? " (--mode auto)" : "",
                       stats.seconds, rays, rays / std::max(stats.seconds, 1e-9));
      }

      if (!reference_file.empty()) {
        reference.seed = options.seed;
        reference.threads = options.threads;
        reference.frame = frame_number;
        reference.estimator = estimator;
        reference.progress = progress_lines("pixels", reference.pixels);
        dl::RenderStats stats;
        dl::ReferenceData data = dl::gather_reference(scene, reference, &stats);
        data.scene_hash = description.source_hash;
        dltools::make_output_folder(reference_file);
        dl::write_reference_data(reference_file, data);
        frame_stats.update({{"reference_data", reference_file},
                            {"reference_records", data.size()},
                            {"reference_samples", reference.samples},
                            {"reference_seconds", stats.seconds},
                            {"reference_shadow_rays", stats.shadow_rays}});
        if (!quiet)
          std::fprintf(stderr,
                       "dlrender: wrote %s: %zu records of %u luminaires, %d samples each, %.2f s\n",
                       reference_file.c_str(), data.size(), data.lights, reference.samples,
                       stats.seconds);
      }
      ++rendered;
      stats_all.push_back(std::move(frame_stats));
    } catch (const dltools::Interrupted&) {
      dltools::exit_interrupted(frame_words("during", frame));
    } catch (const std::exception& e) {
      ++failed;
      std::fprintf(stderr, "dlrender: error: frame %g: %s\n", frame, dltools::describe(e).c_str());
    }
    // A signal during the frame's writes let them finish: its files are whole.
    dltools::exit_if_interrupted(frame_words("after", frame));
  }

  if (!stats_json.empty()) {
    try {
      dltools::make_output_folder(stats_json);
      dl::write_file(stats_json,
                     stats_all.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
    } catch (const std::exception& e) {
      fail(std::string("--stats-json: ") + e.what());
    }
  }
  if (frames.size() > 1 && !quiet) {
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
    std::fprintf(stderr, "dlrender: %zu frames: %d rendered, %d skipped, %d failed, %s\n",
                 frames.size(), rendered, skipped, failed, seconds_text(wall).c_str());
  }
  return failed > 0 ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  dltools::program = "dlrender";
  dltools::catch_interrupts();
  return dltools::run_main([&] { return run(argc, argv); });
}
