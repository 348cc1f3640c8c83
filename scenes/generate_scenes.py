#!/usr/bin/env python3
"""Generate the example scenes of libdirectlight (docs/scene_format.md, version 1).

Writes cornell2.json, cornell2_anim.json, cornell32.json, spheres.json, sunroom.json,
cornell-box.json (which imports cornell-box-original/CornellBox-Original.obj), figure10.json and
manylights.json (which imports meshes/torus_light.obj, also written here) beside this file.
`write_manylights_series` writes the same many-light room with any number of ceiling luminaires
into another folder; bench/light_scaling.py imports it.
Standard library only and deterministic: running it twice gives identical files.

    python3 scenes/generate_scenes.py

Conventions (docs/scene_format.md): right-handed, +y up, linear Rec.709 RGB, degrees. A triangle's
front is (v1 - v0) x (v2 - v0), a quad's front is edge1 x edge2; one-sided luminaires emit only
to the front, so every ceiling luminaire below is built (and checked) to face -y.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

Vec3 = tuple[float, float, float]
Json = dict[str, Any]

HERE = Path(__file__).resolve().parent

# --- Small vector helpers -------------------------------------------------------------------


def sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def length(a: Vec3) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def clean(x: float) -> float | int:
    """Round away float noise (1e-9) and print integral values as integers."""
    r = round(x, 6)
    if r == int(r):
        return int(r)
    return r


def v(*xs: float) -> list[float | int]:
    return [clean(x) for x in xs]


# --- Shape builders -------------------------------------------------------------------------


def quad(name: str, corner: Vec3, edge1: Vec3, edge2: Vec3, material: str,
         emission: Vec3 | None = None) -> Json:
    shape: Json = {"type": "quad", "name": name, "corner": v(*corner), "edge1": v(*edge1),
                   "edge2": v(*edge2), "material": material}
    if emission is not None:
        shape["emission"] = v(*emission)
    return shape


def down_quad(name: str, center_x: float, y: float, center_z: float, size_x: float,
              size_z: float, material: str, emission: Vec3) -> Json:
    """A horizontal emitting quad facing -y: edge1 = +x, edge2 = +z, and x cross z = -y."""
    e1: Vec3 = (size_x, 0.0, 0.0)
    e2: Vec3 = (0.0, 0.0, size_z)
    assert cross(e1, e2)[1] < 0
    corner = (center_x - size_x / 2, y, center_z - size_z / 2)
    return quad(name, corner, e1, e2, material, emission)


def down_triangle(name: str, p0: Vec3, p1: Vec3, p2: Vec3, material: str,
                  emission: Vec3) -> Json:
    """An emitting triangle whose front (v1 - v0) x (v2 - v0) faces -y, reordered if needed."""
    n = cross(sub(p1, p0), sub(p2, p0))
    if n[1] > 0:
        p1, p2 = p2, p1
    n = cross(sub(p1, p0), sub(p2, p0))
    assert n[1] < 0 and abs(n[0]) < 1e-12 and abs(n[2]) < 1e-12, name
    return {"type": "triangles", "name": name,
            "positions": [v(*p0), v(*p1), v(*p2)], "indices": [[0, 1, 2]],
            "material": material, "emission": v(*emission)}


def floor_box(prefix: str, center_x: float, center_z: float, size_x: float, size_z: float,
              height: float, degrees: float, material: str) -> list[Json]:
    """A box standing on y = 0, turned about +y: four sides and a top (the floor closes it)."""
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    local = [(-size_x / 2, -size_z / 2), (size_x / 2, -size_z / 2),
             (size_x / 2, size_z / 2), (-size_x / 2, size_z / 2)]
    # Rotation about +y (right-handed): x' = x cos + z sin, z' = -x sin + z cos.
    pts: list[Vec3] = [(center_x + x * c + z * s, 0.0, center_z - x * s + z * c) for x, z in local]
    shapes: list[Json] = []
    for i, side in enumerate(("back", "right", "front", "left")):
        p, q = pts[i], pts[(i + 1) % 4]
        shapes.append(quad(f"{prefix}_{side}", p, sub(q, p), (0.0, height, 0.0), material))
    top = (pts[0][0], height, pts[0][2])
    shapes.append(quad(f"{prefix}_top", top, sub(pts[1], pts[0]), sub(pts[3], pts[0]), material))
    return shapes


# --- The Cornell-style box shared by cornell2, cornell2_anim and cornell32 --------------------

CORNELL_CAMERA: Json = {"position": [0, 1, 3.5], "look_at": [0, 1, 0], "up": [0, 1, 0],
                        "fov_y": 40, "resolution": [256, 256]}

CORNELL_MATERIALS: Json = {
    "white": {"albedo": [0.73, 0.73, 0.73]},
    "red": {"albedo": [0.63, 0.065, 0.05]},
    "green": {"albedo": [0.14, 0.45, 0.091]},
    "black": {"albedo": [0, 0, 0]},
}


def cornell_walls() -> list[Json]:
    """Floor y=0, ceiling y=2, back wall z=-1, red left x=-1, green right x=1, open at z=+1.

    Surfaces reflect on both sides, so the walls' orientation does not matter.
    """
    return [
        quad("floor", (-1, 0, -1), (0, 0, 2), (2, 0, 0), "white"),
        quad("ceiling", (-1, 2, -1), (2, 0, 0), (0, 0, 2), "white"),
        quad("back_wall", (-1, 0, -1), (2, 0, 0), (0, 2, 0), "white"),
        quad("left_wall", (-1, 0, -1), (0, 2, 0), (0, 0, 2), "red"),
        quad("right_wall", (1, 0, -1), (0, 0, 2), (0, 2, 0), "green"),
    ]


def cornell_boxes() -> list[Json]:
    """The classic pair: a tall box back left, a short box front right, both turned ~17 degrees."""
    return (floor_box("tall_box", -0.335, -0.29, 0.6, 0.6, 1.2, 17.0, "white")
            + floor_box("short_box", 0.335, 0.37, 0.6, 0.6, 0.6, -17.0, "white"))


LAMP_Y = 1.98  # just below the ceiling (y = 2)


def isosceles_lamp(name: str, center_x: float, center_z: float, base: float, height: float,
                   emission: Vec3) -> Json:
    """A triangle at LAMP_Y with its base along x, apex towards -z (the back wall), facing down."""
    p0 = (center_x - base / 2, LAMP_Y, center_z + height / 3)
    p1 = (center_x + base / 2, LAMP_Y, center_z + height / 3)
    p2 = (center_x, LAMP_Y, center_z - 2 * height / 3)
    return down_triangle(name, p0, p1, p2, "black", emission)


def cornell2_lamps() -> list[Json]:
    return [isosceles_lamp("lamp_cool", -0.35, -0.05, 0.5, 0.43, (15, 15, 15)),
            isosceles_lamp("lamp_warm", 0.35, 0.1, 0.5, 0.43, (15, 12, 8))]


def cornell2() -> Json:
    return {"directlight": 1, "camera": dict(CORNELL_CAMERA), "materials": CORNELL_MATERIALS,
            "shapes": cornell_walls() + cornell_boxes() + cornell2_lamps()}


def cornell2_anim() -> Json:
    """cornell2 at 64x64 over 24 frames: the camera moves right and up, lamp_warm dims to 10%."""
    scene = cornell2()
    scene["camera"] = dict(CORNELL_CAMERA, resolution=[64, 64])
    scene["animation"] = {
        "frames": [1, 24],
        "tracks": [
            {"target": "camera.position", "keys": [[1, [0, 1, 3.5]], [24, [0.6, 1.3, 3.2]]]},
            {"target": "lamp_warm.emission", "keys": [[1, [15, 12, 8]], [24, [1.5, 1.2, 0.8]]]},
        ],
    }
    return scene


def cornell32() -> Json:
    """32 small ceiling triangles (8 x 4 grid), radiances 1..100, boxes and a shelf at y = 1.5."""
    tints: list[Vec3] = [(1.0, 1.0, 1.0), (1.0, 0.8, 0.6), (0.7, 0.85, 1.0)]
    leg = 0.1  # right-triangle legs; area 0.005 each
    lamps: list[Json] = []
    for row in range(4):
        for col in range(8):
            k = row * 8 + col
            # A fixed permutation (13 is coprime to 32) spreads the log-spaced radiances over the
            # grid: max channel = 100^(j/31), exactly 1 for j = 0 and 100 for j = 31.
            j = (k * 13) % 32
            level = 100.0 ** (j / 31.0)
            tint = tints[k % 3]
            emission = (round(level * tint[0], 4), round(level * tint[1], 4),
                        round(level * tint[2], 4))
            cx = -0.7 + 0.2 * col
            cz = -0.6 + 0.4 * row
            x0, z0 = cx - leg / 3, cz + leg / 3  # right-angle corner; centroid at (cx, cz)
            lamps.append(down_triangle(f"lamp_{k:02d}", (x0, LAMP_Y, z0),
                                       (x0, LAMP_Y, z0 - leg), (x0 + leg, LAMP_Y, z0),
                                       "black", emission))
    occluders = (floor_box("tall_box", 0.4, -0.35, 0.5, 0.5, 1.0, -20.0, "white")
                 + floor_box("short_box", -0.45, 0.45, 0.5, 0.5, 0.5, 15.0, "white")
                 # A thin shelf under the 9 lamps of columns 0-2, rows 0-2.
                 + [quad("shelf", (-0.95, 1.5, -0.75), (0.75, 0, 0), (0, 0, 1.05), "white")])
    return {"directlight": 1, "camera": dict(CORNELL_CAMERA), "materials": CORNELL_MATERIALS,
            "shapes": cornell_walls() + occluders + lamps}


# --- spheres.json: Fig. 2/3, spherical luminaires of different sizes and distances ----------


def spheres() -> Json:
    """A 12 x 8 floor and a back wall lit by four spheres, each giving ~3 W/m^2 on the floor below.

    The irradiance at the floor point straight below a sphere of radiance L, radius r and centre
    height d is E = pi L (r / d)^2, so L = E d^2 / (pi r^2) before the tint.
    """
    target_e = 3.0
    specs: list[tuple[str, Vec3, float, Vec3]] = [
        ("sphere_tiny", (-1.8, 0.3, 0.9), 0.05, (1.0, 0.85, 0.6)),
        ("sphere_small", (-0.4, 0.6, -0.2), 0.15, (0.6, 0.8, 1.0)),
        ("sphere_medium", (1.3, 1.0, 0.7), 0.3, (1.0, 1.0, 1.0)),
        ("sphere_large", (0.4, 2.5, -2.2), 0.6, (1.0, 0.7, 0.5)),
    ]
    shapes: list[Json] = [
        quad("floor", (-6, 0, -4), (0, 0, 8), (12, 0, 0), "floor"),
        quad("back_wall", (-6, 0, -4), (12, 0, 0), (0, 5, 0), "wall"),
    ]
    for name, center, radius, tint in specs:
        le = target_e * center[1] ** 2 / (math.pi * radius ** 2)
        shapes.append({"type": "sphere", "name": name, "center": v(*center), "radius": radius,
                       "material": "black",
                       "emission": [round(le * t, 2) for t in tint]})
    return {
        "directlight": 1,
        "camera": {"position": [0, 3.4, 5.2], "look_at": [0, 0.9, -0.8], "up": [0, 1, 0],
                   "fov_y": 45, "resolution": [256, 192]},
        "materials": {"floor": {"albedo": [0.7, 0.7, 0.7]},
                      "wall": {"albedo": [0.6, 0.6, 0.6]},
                      "black": {"albedo": [0, 0, 0]}},
        "shapes": shapes,
    }


# --- sunroom.json: the room at noon with the shades fully closed -----------------------------

ROOM_X = 2.0     # walls at x = +-2
ROOM_Z = 2.0     # walls at z = +-2; the window is in the back wall z = -2
ROOM_H = 2.5     # ceiling height
OVERLAP = 0.05   # every room surface runs this far past the others: no cracks at the corners
LAP_STEP = 0.001  # the window wall's sill and head pieces sit this far outside its plane
WIN_X = 0.8      # window opening x in [-0.8, 0.8]
WIN_Y0 = 0.8     # window sill
WIN_Y1 = 2.0     # window head
GAP = 0.03       # the shade stops this far above the sill
SHADE_INSET = 0.01   # the shade hangs this far inside the wall plane ...
SHADE_LAP = 0.05     # ... and laps the wall by this much at the sides and the top
SUN_ELEVATION = 30.0  # degrees above the horizon
SUN_AZIMUTH = 15.0    # degrees from -z towards +x


def sun_direction() -> Vec3:
    el, az = math.radians(SUN_ELEVATION), math.radians(SUN_AZIMUTH)
    return (math.sin(az) * math.cos(el), math.sin(el), -math.cos(az) * math.cos(el))


def sunroom() -> Json:
    x0, x1 = -ROOM_X - OVERLAP, ROOM_X + OVERLAP
    z0, z1 = -ROOM_Z - OVERLAP, ROOM_Z + OVERLAP
    y0, y1 = -OVERLAP, ROOM_H + OVERLAP
    w, d, h = x1 - x0, z1 - z0, y1 - y0
    zb = -ROOM_Z  # the window wall's plane
    shapes: list[Json] = [
        quad("floor", (x0, 0, z0), (0, 0, d), (w, 0, 0), "floor"),
        quad("ceiling", (x0, ROOM_H, z0), (w, 0, 0), (0, 0, d), "ceiling"),
        quad("front_wall", (x0, y0, ROOM_Z), (0, h, 0), (w, 0, 0), "wall"),
        quad("left_wall", (-ROOM_X, y0, z0), (0, h, 0), (0, 0, d), "wall"),
        quad("right_wall", (ROOM_X, y0, z0), (0, 0, d), (0, h, 0), "wall"),
        # The window wall, four quads around the opening [-WIN_X, WIN_X] x [WIN_Y0, WIN_Y1]. The
        # jambs run the full height in the wall plane; the sill and head pieces sit LAP_STEP
        # outside it and run OVERLAP into the jambs, so the pieces overlap (no crack whatever the
        # intersector) without being coplanar (no z-fighting, no self-shadowing between them).
        quad("back_wall_left", (x0, y0, zb), (-WIN_X - x0, 0, 0), (0, h, 0), "wall"),
        quad("back_wall_right", (WIN_X, y0, zb), (x1 - WIN_X, 0, 0), (0, h, 0), "wall"),
        quad("back_wall_below", (-WIN_X - OVERLAP, y0, zb - LAP_STEP),
             (2 * (WIN_X + OVERLAP), 0, 0), (0, WIN_Y0 - y0, 0), "wall"),
        quad("back_wall_above", (-WIN_X - OVERLAP, WIN_Y1, zb - LAP_STEP),
             (2 * (WIN_X + OVERLAP), 0, 0), (0, y1 - WIN_Y1, 0), "wall"),
        # The closed shade, just inside the wall plane; only the strip
        # y in [WIN_Y0, WIN_Y0 + GAP] of the opening stays open.
        quad("shade", (-WIN_X - SHADE_LAP, WIN_Y0 + GAP, zb + SHADE_INSET),
             (2 * (WIN_X + SHADE_LAP), 0, 0), (0, WIN_Y1 + SHADE_LAP - WIN_Y0 - GAP, 0), "shade"),
    ]
    k = 0
    for lz in (-1.0, 1.0):
        for lx in (-1.5, -0.5, 0.5, 1.5):
            shapes.append(down_quad(f"ceiling_light_{k}", lx, ROOM_H - 0.02, lz, 0.2, 0.2,
                                    "black", (5, 5, 5)))
            k += 1
    return {
        "directlight": 1,
        "camera": {"position": [0.9, 1.4, 1.2], "look_at": [-0.2, 0.55, -1.5], "up": [0, 1, 0],
                   "fov_y": 60, "resolution": [256, 192]},
        "materials": {"floor": {"albedo": [0.55, 0.45, 0.35]},
                      "wall": {"albedo": [0.75, 0.75, 0.72]},
                      "ceiling": {"albedo": [0.8, 0.8, 0.8]},
                      "shade": {"albedo": [0.8, 0.75, 0.65]},
                      "black": {"albedo": [0, 0, 0]}},
        "shapes": shapes,
        "sun": {"direction": v(*sun_direction()), "irradiance": [1000, 950, 900],
                "angular_diameter": 0.53},
    }


# --- cornell-box.json: the public-domain OBJ Cornell box, imported ------------------------


def cornell_box() -> Json:
    """cornell-box-original/CornellBox-Original.obj as is: its one quad light (material `light`,
    Ke 170 120 40) at y = 1.98 is wound to face -y, so no two_sided override is needed."""
    return {"directlight": 1, "camera": dict(CORNELL_CAMERA),
            "shapes": [{"type": "obj", "name": "cornell_box",
                        "file": "cornell-box-original/CornellBox-Original.obj"}]}


# --- figure10.json: Fig. 10, a luminaire whose centre is behind a lit surface's tangent plane --

PARTITION_Z = -1.0    # the partition (the main room's back wall) lies in the plane z = -1 ...
PARTITION_TOP = 1.6   # ... and stops 0.4 below the ceiling
ALCOVE_Z = -1.8       # the space behind it ends at a full-height rear wall
STRADDLE_Z0 = -1.6    # the large panel spans z in [-1.6, -0.76], so 0.24 of its depth is in front
STRADDLE_DEPTH = 0.84


def figure10() -> Json:
    """A room whose back wall is a partition stopping 0.4 below the ceiling, with a large ceiling
    panel that reaches over its top: the panel's two triangles have their centroids behind the
    partition's plane (z = -1.32 and -1.04) while a strip of the panel is in front of it.

    The partition's front (normal +z) therefore sees part of the panel above its tangent plane but
    neither centroid: estimating alpha at the centroids gives the panel 0 there (Fig. 10).
    A small second lamp near the front lights the partition too, so the union has another
    luminaire to give the probability to.
    """
    c: Vec3 = (-0.8, LAMP_Y, STRADDLE_Z0)
    e1: Vec3 = (1.6, 0.0, 0.0)
    e2: Vec3 = (0.0, 0.0, STRADDLE_DEPTH)
    assert cross(e1, e2)[1] < 0  # faces down
    # The loader splits a quad into (c, c+e1, c+e1+e2) and (c, c+e1+e2, c+e2): centroid depths
    # z0 + d/3 and z0 + 2d/3, both behind the partition, while the far edge z0 + d is in front.
    assert STRADDLE_Z0 + 2 * STRADDLE_DEPTH / 3 < PARTITION_Z < STRADDLE_Z0 + STRADDLE_DEPTH
    assert ALCOVE_Z < STRADDLE_Z0 and LAMP_Y > PARTITION_TOP
    z0, d = ALCOVE_Z, 1.0 - ALCOVE_Z  # the room runs from the rear wall to the open side z = 1
    shapes: list[Json] = [
        quad("floor", (-1, 0, z0), (0, 0, d), (2, 0, 0), "white"),
        quad("ceiling", (-1, 2, z0), (2, 0, 0), (0, 0, d), "white"),
        quad("rear_wall", (-1, 0, z0), (2, 0, 0), (0, 2, 0), "white"),
        quad("left_wall", (-1, 0, z0), (0, 2, 0), (0, 0, d), "red"),
        quad("right_wall", (1, 0, z0), (0, 0, d), (0, 2, 0), "green"),
        quad("partition", (-1, 0, PARTITION_Z), (2, 0, 0), (0, PARTITION_TOP, 0), "white"),
        quad("lamp_straddle", c, e1, e2, "black", (8, 8, 8)),
        down_quad("lamp_front", 0.0, LAMP_Y, 0.3, 0.3, 0.3, "black", (10, 10, 10)),
    ]
    return {"directlight": 1,
            "camera": dict(CORNELL_CAMERA, resolution=[64, 64]),
            "materials": CORNELL_MATERIALS, "shapes": shapes}


# --- manylights.json and the light-scaling series: thousands of small ceiling luminaires ------
#
# The Cornell-style box with a black ceiling that holds a grid of small emissive triangles at
# LAMP_Y, a shelf and the two classic boxes as occluders and, in manylights.json, an emissive torus
# read from an OBJ. A fixed fraction of the grid faces up, towards the black ceiling: those
# luminaires light nothing but the black ceiling and the black cornice strip at the top of the
# walls, so they contribute exactly nothing to the image (a test of light-tree culling).

ML_HALF = 0.9            # the grid covers x and z in [-0.9, 0.9]
ML_FILL = 0.5            # each lamp quad is this fraction of its grid cell along x and along z
ML_CORNICE_Y = 1.96      # the walls are black from here to the ceiling
ML_POWER = 20.0          # W: the grid's total emitted power (mean over channels), for every N
ML_AWAY = 0.25           # fraction of the grid's luminaires that face up, and of its power
ML_LEVELS = 8            # brightness levels 30^(j/7), j = 0..7 (before the normalisation)
ML_TINTS: dict[str, Vec3] = {"neutral": (1.0, 1.0, 1.0), "warm": (1.0, 0.75, 0.5),
                             "cool": (0.6, 0.8, 1.0)}
ML_TORUS_FILE = "meshes/torus_light.obj"
ML_TORUS_MTL = "torus_light.mtl"
ML_TORUS_KE: Vec3 = (8.0, 3.0, 1.0)
ML_TORUS_MAJOR, ML_TORUS_MINOR = 1.0, 0.3   # in the OBJ; the scene scales it by ML_TORUS_SCALE
ML_TORUS_SEGMENTS = (24, 10)                # around the ring, around the tube: 480 triangles
ML_TORUS_SCALE = 0.15
ML_TORUS_CENTER: Vec3 = (0.335, 0.8, 0.37)  # above the short box (top at y = 0.6)
ML_TORUS_TILT = 20.0                        # degrees about +x


def mix(k: int, salt: int) -> int:
    """A fixed 64-bit integer hash (splitmix64's finaliser) of k and salt: deterministic
    pseudo-random choices without the random module's version-dependent streams."""
    z = (k * 0x9E3779B97F4A7C15 + salt * 0xD1B54A32D192ED03 + 0x632BE59BD9B4E019) & (2**64 - 1)
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & (2**64 - 1)
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & (2**64 - 1)
    return z ^ (z >> 31)


def grid_shape(n_triangles: int) -> tuple[int, int]:
    """(columns along x, rows along z) of a grid of n_triangles / 2 quads, as near 2 : 1 as the
    divisors allow (the perspective shortens the rows). N = 4 r^2 gives exactly 2r x r."""
    if n_triangles < 2 or n_triangles % 2:
        raise ValueError(f"the ceiling grid needs an even number of triangles >= 2, got {n_triangles}")
    quads = n_triangles // 2
    target = math.sqrt(quads / 2)
    rows = min((r for r in range(1, quads + 1) if quads % r == 0),
               key=lambda r: (abs(math.log(r / target)), r))
    return quads // rows, rows


def round_sig(x: float, digits: int = 5) -> float:
    return float(f"{x:.{digits}g}")


def ceiling_grid(n_triangles: int, power: float = ML_POWER, away: float = ML_AWAY,
                 ) -> tuple[list[Json], dict[str, Any]]:
    """The grid's shapes and a summary (counts, powers, the facing-away set).

    Each grid cell holds one quad of ML_FILL^2 of the cell's area, split into two luminaire
    triangles, so the grid's total luminaire area is the same for every N. Quad k (row-major,
    rows from the back wall) gets the brightness level 30^(j/7) with j = mix(k, 1) mod 8 and the
    tint mix(k, 2) mod 3. round(away * quads) quads face up: those of the block of columns
    < C/2 and rows < R/4 (back left), then the others with the smallest mix(k, 3) until the count
    is reached. The down-facing set is scaled to (1 - away) * power and the up-facing set to
    away * power (mean over channels), so power-proportional selection spends exactly `away` of
    its samples on luminaires that light nothing, whatever N. Triangles of the same level, tint
    and facing form one "triangles" shape (every triangle is its own luminaire).
    """
    cols, rows = grid_shape(n_triangles)
    quads = cols * rows
    dx, dz = 2 * ML_HALF / cols, 2 * ML_HALF / rows
    sx, sz = ML_FILL * dx, ML_FILL * dz
    tri_area = sx * sz / 2
    tint_names = list(ML_TINTS)
    n_away = round(away * quads)
    block = [r * cols + c for r in range(rows // 4) for c in range(cols // 2)][:n_away]
    in_block = set(block)
    rest = sorted((k for k in range(quads) if k not in in_block), key=lambda k: mix(k, 3))
    up = in_block | set(rest[:n_away - len(block)])
    assert len(up) == n_away

    level = [30.0 ** ((mix(k, 1) % ML_LEVELS) / (ML_LEVELS - 1)) for k in range(quads)]
    tint = [tint_names[mix(k, 2) % 3] for k in range(quads)]

    def scale(facing_up: bool, share: float) -> float:
        weight = sum(level[k] * sum(ML_TINTS[tint[k]]) / 3 for k in range(quads)
                     if (k in up) == facing_up)
        return share * power / (math.pi * 2 * tri_area * weight) if weight > 0 else 0.0

    s_up, s_down = scale(True, away), scale(False, 1 - away)
    groups: dict[tuple[str, int, str], Json] = {}
    totals = {"down": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 0.0]}
    for k in range(quads):
        r, c = divmod(k, cols)
        facing = "up" if k in up else "down"
        j = mix(k, 1) % ML_LEVELS
        key = (facing, j, tint[k])
        if key not in groups:
            s = s_up if facing == "up" else s_down
            le = tuple(round_sig(s * level[k] * t) for t in ML_TINTS[tint[k]])
            groups[key] = {"type": "triangles", "name": f"lamps_{facing}_l{j}_{tint[k]}",
                           "positions": [], "indices": [], "material": "black",
                           "emission": v(*le)}
        g = groups[key]
        cx, cz = -ML_HALF + (c + 0.5) * dx, -ML_HALF + (r + 0.5) * dz
        x0, z0 = cx - sx / 2, cz - sz / 2
        base = len(g["positions"])
        corners: list[Vec3] = [(x0, LAMP_Y, z0), (x0 + sx, LAMP_Y, z0),
                               (x0 + sx, LAMP_Y, z0 + sz), (x0, LAMP_Y, z0 + sz)]
        g["positions"] += [v(*p) for p in corners]
        # (x0,z0) -> +x -> +x+z: (v1 - v0) x (v2 - v0) = +x cross +z = -y, facing down.
        tris = [[0, 1, 2], [0, 2, 3]] if facing == "down" else [[0, 2, 1], [0, 3, 2]]
        for t in tris:
            n = cross(sub(corners[t[1]], corners[t[0]]), sub(corners[t[2]], corners[t[0]]))
            assert (n[1] < 0) == (facing == "down") and n[1] != 0
            g["indices"].append([base + i for i in t])
        for ch in range(3):
            totals[facing][ch] += 2 * math.pi * tri_area * g["emission"][ch]
    shapes = [groups[key] for key in sorted(groups)]
    summary = {"triangles": 2 * quads, "grid": [cols, rows], "facing_up": 2 * n_away,
               "triangle_area": tri_area,
               "power_down": [round(x, 4) for x in totals["down"]],
               "power_up": [round(x, 4) for x in totals["up"]],
               "power": [round(a + b, 4) for a, b in zip(totals["down"], totals["up"])]}
    return shapes, summary


def torus_obj() -> tuple[str, str, dict[str, Any]]:
    """A low-poly torus about +y (ring radius ML_TORUS_MAJOR, tube ML_TORUS_MINOR) as OBJ and MTL
    text, every face wound to face outwards; and a summary (triangles, area)."""
    nu, nv = ML_TORUS_SEGMENTS
    big, small = ML_TORUS_MAJOR, ML_TORUS_MINOR
    lines = ["# An emissive low-poly torus for scenes/manylights.json, written by",
             "# scenes/generate_scenes.py (edit the script, not this file).",
             f"mtllib {ML_TORUS_MTL}"]
    pts: list[Vec3] = []
    for i in range(nu):
        u = 2 * math.pi * i / nu
        for j in range(nv):
            w = 2 * math.pi * j / nv
            pts.append(((big + small * math.cos(w)) * math.cos(u), small * math.sin(w),
                        (big + small * math.cos(w)) * math.sin(u)))
    lines += [f"v {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}" for p in pts]
    lines.append("usemtl torus_glow")
    area = 0.0
    for i in range(nu):
        for j in range(nv):
            a, b = i * nv + j, ((i + 1) % nu) * nv + j
            c, d = ((i + 1) % nu) * nv + (j + 1) % nv, i * nv + (j + 1) % nv
            for tri in ((a, b, c), (a, c, d)):
                p0, p1, p2 = (pts[t] for t in tri)
                n = cross(sub(p1, p0), sub(p2, p0))
                centroid = tuple((p0[k] + p1[k] + p2[k]) / 3 for k in range(3))
                ring = math.hypot(centroid[0], centroid[2])
                axis_point = (centroid[0] * big / ring, 0.0, centroid[2] * big / ring)
                out = sub(centroid, axis_point)  # type: ignore[arg-type]
                if n[0] * out[0] + n[1] * out[1] + n[2] * out[2] < 0:
                    tri = (tri[0], tri[2], tri[1])
                    n = (-n[0], -n[1], -n[2])
                area += length(n) / 2
                lines.append("f " + " ".join(str(t + 1) for t in tri))
    mtl = ("# The torus's material: black (albedo 0), emitting Ke (radiance, W sr^-1 m^-2).\n"
           "newmtl torus_glow\n"
           "Kd 0 0 0\n"
           f"Ke {' '.join(str(clean(x)) for x in ML_TORUS_KE)}\n")
    return "\n".join(lines) + "\n", mtl, {"triangles": 2 * nu * nv, "area": area}


def manylights_walls() -> list[Json]:
    """cornell_walls with a black ceiling and a black cornice y in [ML_CORNICE_Y, 2] on the three
    walls, so the luminaires facing up (and everything above LAMP_Y) light only black surfaces."""
    h, top = ML_CORNICE_Y, 2.0 - ML_CORNICE_Y
    return [
        quad("floor", (-1, 0, -1), (0, 0, 2), (2, 0, 0), "white"),
        quad("ceiling", (-1, 2, -1), (2, 0, 0), (0, 0, 2), "black"),
        quad("back_wall", (-1, 0, -1), (2, 0, 0), (0, h, 0), "white"),
        quad("left_wall", (-1, 0, -1), (0, h, 0), (0, 0, 2), "red"),
        quad("right_wall", (1, 0, -1), (0, 0, 2), (0, h, 0), "green"),
        quad("back_cornice", (-1, h, -1), (2, 0, 0), (0, top, 0), "black"),
        quad("left_cornice", (-1, h, -1), (0, top, 0), (0, 0, 2), "black"),
        quad("right_cornice", (1, h, -1), (0, 0, 2), (0, top, 0), "black"),
    ]


def manylights_room(n_triangles: int = 4096, mesh_light: str | None = ML_TORUS_FILE,
                    resolution: tuple[int, int] = (128, 128), power: float = ML_POWER,
                    away: float = ML_AWAY) -> tuple[Json, dict[str, Any]]:
    """The many-light room with n_triangles ceiling luminaires and, unless mesh_light is None,
    the torus OBJ at that path (relative to the scene file). Returns the scene and a summary."""
    grid, summary = ceiling_grid(n_triangles, power, away)
    occluders = (cornell_boxes()
                 # A thin shelf at y = 1.5 on the right, under the back right of the grid.
                 + [quad("shelf", (0.2, 1.5, -0.8), (0.75, 0, 0), (0, 0, 0.9), "white")])
    shapes = manylights_walls() + occluders + grid
    if mesh_light is not None:
        shapes.append({"type": "obj", "name": "torus_light", "file": mesh_light,
                       "transform": {"translate": v(*ML_TORUS_CENTER),
                                     "rotate": [1, 0, 0, ML_TORUS_TILT],
                                     "scale": ML_TORUS_SCALE}})
    scene = {"directlight": 1,
             "camera": dict(CORNELL_CAMERA, resolution=list(resolution)),
             "materials": CORNELL_MATERIALS, "shapes": shapes}
    return scene, summary


def write_torus(folder: Path) -> Path:
    """Write meshes/torus_light.obj and .mtl under folder; returns the OBJ's path."""
    obj, mtl, _ = torus_obj()
    path = folder / ML_TORUS_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(obj, encoding="utf-8")
    (path.parent / ML_TORUS_MTL).write_text(mtl, encoding="utf-8")
    return path


def write_manylights_series(folder: Path, counts: list[int], mesh_light: bool = False,
                            resolution: tuple[int, int] = (128, 128), power: float = ML_POWER,
                            away: float = ML_AWAY) -> dict[int, tuple[Path, dict[str, Any]]]:
    """The light-scaling series: manylights_N.json for each N in counts, in folder (created),
    each the same room with N ceiling triangles of the same total power (and, with mesh_light,
    the torus, written beside them). Returns {N: (path, summary)}."""
    folder.mkdir(parents=True, exist_ok=True)
    if mesh_light:
        write_torus(folder)
    out: dict[int, tuple[Path, dict[str, Any]]] = {}
    for n in counts:
        scene, summary = manylights_room(n, ML_TORUS_FILE if mesh_light else None, resolution,
                                         power, away)
        path = folder / f"manylights_{n}.json"
        # Compact: the large series files are never read by people.
        path.write_text(json.dumps(scene, separators=(",", ":")) + "\n", encoding="utf-8")
        out[n] = (path, summary)
    return out


def manylights() -> Json:
    return manylights_room()[0]


# --- Output -----------------------------------------------------------------------------------


def dumps(value: Any, indent: int = 0, width: int = 100, prefix: int = 0) -> str:
    """JSON with a 2-space indent; a nested array or object that fits on its line stays on one.

    `prefix` is the length of what precedes the value on its line (indent and key).
    """
    flat = json.dumps(value, separators=(", ", ": "))
    if not isinstance(value, (dict, list)) or (indent > 0 and prefix + len(flat) + 1 <= width):
        return flat
    pad = " " * (indent + 2)
    if isinstance(value, list):
        items = [pad + dumps(x, indent + 2, width, len(pad)) for x in value]
        return "[\n" + ",\n".join(items) + "\n" + " " * indent + "]"
    items = []
    for k, x in value.items():
        key = pad + json.dumps(k) + ": "
        items.append(key + dumps(x, indent + 2, width, len(key)))
    return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"


SCENES = {
    "cornell2.json": cornell2,
    "cornell2_anim.json": cornell2_anim,
    "cornell32.json": cornell32,
    "spheres.json": spheres,
    "sunroom.json": sunroom,
    "cornell-box.json": cornell_box,
    "figure10.json": figure10,
    "manylights.json": manylights,
}


def main() -> None:
    for filename, build in SCENES.items():
        text = dumps(build()) + "\n"
        json.loads(text)  # always valid JSON
        (HERE / filename).write_text(text, encoding="utf-8")
        print(f"wrote {HERE / filename}")
    print(f"wrote {write_torus(HERE)}")


if __name__ == "__main__":
    main()
