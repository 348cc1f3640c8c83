#pragma once
// Evaluating a scene's animation at a frame: the JSON animation tracks, and the node animations
// of imported glTF files.

#include <directlight/export.h>
#include <directlight/scene_description.h>

#include <utility>

namespace dl {

// The scene at `frame` (fractional frames interpolate).
//
// JSON tracks are evaluated at the frame itself. glTF node animations are evaluated at glTF time
// t = (frame - F) / fps seconds, F being the first frame of the scene's `animation` block, or 1
// if it has none, so the first frame is glTF time 0 (Blender's convention); before the first key
// and after the last, the end values hold. The meshes, camera and sun of animated nodes come back
// placed at that time: mesh positions multiplied by the node's matrix (the shape's `transform`
// still applies on top), the camera's position, look_at and up and the sun's direction taken from
// it, and their `node_animation` reset, so the result is a static scene. Node animations apply
// first, tracks after (a camera.position track wins over an animated glTF camera). A scene with
// neither is returned unchanged.
//
// Throws dl::Error if frame is not finite, if fps is not finite and > 0, if a node's matrix at that time makes mesh
// positions non-finite or a camera or sun degenerate (e.g. an animated scale of 0), or if the
// frame's camera or sun cannot be traced, static or animated ("FILE: camera.position at frame 2:
// ..."): a position beyond +-1e17, look_at equal to position, up zero or along the view, fov_y
// outside (0, 180), a zero sun direction, a sun radiance above 1e15.
DL_API SceneDescription at_frame(const SceneDescription& scene, double frame, double fps = 24.0);

// The frames the scene's animation covers, inclusive: the `animation` block's [first, last] if the
// scene has one; else, if an imported glTF file is animated, [1, 1 + ceil(gltf_animation_seconds
// * fps)], whose last frame is the first at or after the animation's end (times within 1e-4 of a
// frame count as on it, for float key times); else [1, 1]. Throws dl::Error if fps is not finite
// and > 0.
DL_API std::pair<int, int> frame_range(const SceneDescription& scene, double fps = 24.0);

}  // namespace dl
