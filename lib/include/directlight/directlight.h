#pragma once
// The whole public API of libdirectlight.

#include <directlight/alpha_model.h>
#include <directlight/animation.h>
#include <directlight/bsdf.h>
#include <directlight/direct_lighting.h>
#include <directlight/error.h>
#include <directlight/image_io.h>
#include <directlight/light_sampler.h>
#include <directlight/luminaire.h>
#include <directlight/reference_data.h>
#include <directlight/render.h>
#include <directlight/render_settings.h>
#include <directlight/rng.h>
#include <directlight/sampler.h>
#include <directlight/scene.h>
#include <directlight/scene_description.h>
#include <directlight/scene_loader.h>
