#pragma once
// The whole public API of libdirectlight: directlight::core's headers, then directlight::io's.
// A renderer that builds its scenes in code needs only the first group (link directlight::core).

// directlight::core, from the leaves up: plain data, lights, the scene, estimators, rendering.
#include <directlight/error.h>
#include <directlight/file_io.h>
#include <directlight/rng.h>
#include <directlight/sampler.h>
#include <directlight/scene_description.h>
#include <directlight/camera.h>
#include <directlight/film.h>
#include <directlight/animation.h>
#include <directlight/bsdf.h>
#include <directlight/alpha_model.h>
#include <directlight/visibility_grid.h>
#include <directlight/luminaire.h>
#include <directlight/light_sampler.h>
#include <directlight/scene.h>
#include <directlight/direct_lighting.h>
#include <directlight/render.h>
#include <directlight/render_settings.h>
#include <directlight/reference_data.h>
#include <directlight/reference_gathering.h>

// directlight::io: scene files and images.
#include <directlight/scene_loader.h>
#include <directlight/image_io.h>
