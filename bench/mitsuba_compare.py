#!/usr/bin/env python3
"""Mitsuba 3 and dlrender side by side on the repo's scenes (a benchmark, not a test).

Each scene JSON (docs/scene_format.md) is converted in memory into a Mitsuba 3 scene (mi.load_dict,
meshes built with mi.Mesh) and rendered with Mitsuba's `direct` integrator (direct lighting
only) in many configurations: emitter sampling alone (emitter_samples=1, bsdf_samples=0) or MIS
(1 + 1), each sampler (independent, stratified, multijitter, orthogonal, ldsampler), emitters
chosen uniformly or by power (Mitsuba 3.5+'s per-emitter `sampling_weight`), and emissive
triangles as one Mitsuba emitter per triangle (dlrender's luminaire) or batched into one mesh
per emission value. dlrender renders the same scene, size, spp and threads with its default
options and the alternatives (--alpha estimate/tree/power/uniform, --mode per-light, union and
sun+union with a sun, --triangle-sampling area), each labelled by the mode and alpha its
--stats-json reports.

Every image is compared with a high-spp reference: the mean r = (r1 + r2) / 2 of two dlrender
renders with different seeds (--mode per-light --no-emitted at 1024 spp; over 128 luminaires
--mode union --alpha power at 4096 spp), or --reference FILE[,FILE2]. The reference's own noise
adds Var(r) to every MSE against it, which pulls every efficiency ratio towards 1; for
independent unbiased renders Var(r) = (v1 + v2) / 4 = E[MSE(r1, r2)] / 4, so MSE(r1, r2) / 4
estimates it without bias (dlrender's --variance-out only bounds it from above with Sobol
numbers). Each row reports the raw MSE (all pixels and channels) and the corrected MSE = raw -
that estimate; efficiency = 1 / (corrected MSE x median seconds). A corrected MSE below 2
standard errors of the estimate is lost in the reference's noise: 2 standard errors stands in
for it and the efficiency and its ratio are marked as bounds (">=", "<="). One --reference FILE: no
correction (its noise is unknown).

Luminaires seen directly: dlrender --no-emitted leaves out the emission of luminaires hit by
camera rays (it still shades their own material). Mitsuba's `direct` always adds it, and its
hide_emitters flag is not the same thing: it continues the camera ray *through* area emitters
and shades what lies behind them. So for every timed Mitsuba render the script also renders an
"emission only" pass of the same scene with every BSDF black, with the same sensor, sampler,
spp and seed: the same camera rays, so the same directly-seen emission sample for sample, and
subtracts it (not timed: computing Le at the first hit costs Mitsuba next to nothing).

Timing: Mitsuba runs in this process. Each configuration renders once to warm up (tracing and
LLVM compilation, into an empty Dr.Jit kernel cache unless --jit-cache warm: reported as
"first"), then --repeats timed renders with seeds 1, 2, ... (wall time of mi.render up to the
image in numpy, scene loading excluded). dlrender is a whole process per render; its time is the render_seconds of its
--stats-json (scene loading and image writing excluded), its process wall time is recorded too.
Each repeat times every Mitsuba configuration once and then every dlrender configuration once,
so that load drift on a shared machine reaches both alike. Only one Mitsuba scene is alive at a
time (Dr.Jit dispatches every emitter call over all live emitters of the process, so variants
kept side by side slow each other down): each repeat builds each scene variant anew and renders
every configuration once untimed before its timed render.

Run it with the virtual environment that has mitsuba (see bench/mitsuba_README_section.md):

  /work/mitsuba-venv/bin/python bench/mitsuba_compare.py scenes/cornell32.json scenes/sunroom.json \\
      --spp 64 --repeats 3 -o out/mitsuba_compare.json
"""

from __future__ import annotations

import argparse
import gc
import glob
import hashlib
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DLRENDER = REPO_ROOT / "build" / "release" / "tools" / "dlrender"
SAMPLERS = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler")
STRATEGIES = {"emitter": (1, 0), "mis": (1, 1)}
SELECTIONS = ("uniform", "power")
GROUPINGS = ("triangle", "emission")


class Unconvertible(Exception):
    """A scene feature that has no Mitsuba 3 equivalent we trust."""


# --------------------------------------------------------------------------------------------
# The scene, read from the JSON format (docs/scene_format.md, version 1)
# --------------------------------------------------------------------------------------------

def luminance(c: Sequence[float]) -> float:
    """Rec.709 luminance, the weight dlrender's --alpha power uses."""
    return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]


@dataclass
class Material:
    albedo: tuple[float, float, float] = (0.5, 0.5, 0.5)
    specular: Optional[tuple[float, float, float]] = None
    exponent: float = 0.0


@dataclass
class TriangleShape:
    """Triangles of one scene shape (or one material of an OBJ), world space."""
    name: str
    triangles: np.ndarray  # (n, 3, 3) float64: triangle, vertex, xyz
    material: Material
    emission: tuple[float, float, float] = (0.0, 0.0, 0.0)
    two_sided: bool = False
    exponent: float = 0.0

    @property
    def emissive(self) -> bool:
        return max(self.emission) > 0.0


@dataclass
class SphereShape:
    name: str
    center: np.ndarray
    radius: float
    material: Material
    emission: tuple[float, float, float] = (0.0, 0.0, 0.0)
    exponent: float = 0.0

    @property
    def emissive(self) -> bool:
        return max(self.emission) > 0.0


@dataclass
class Sun:
    direction: np.ndarray  # unit vector towards the sun
    irradiance: tuple[float, float, float]
    angular_diameter: float  # degrees


@dataclass
class Camera:
    position: np.ndarray
    look_at: np.ndarray
    up: np.ndarray
    fov_y: float
    resolution: tuple[int, int]


@dataclass
class Scene:
    path: Path
    camera: Camera
    meshes: list[TriangleShape]
    spheres: list[SphereShape]
    sun: Optional[Sun]
    notes: list[str] = field(default_factory=list)      # conversions that are exact or nearly
    inexact: list[str] = field(default_factory=list)    # conversions that change the image

    def luminaire_count(self) -> int:
        """dlrender's luminaires: each emissive triangle, each emissive sphere, the sun."""
        n = sum(len(m.triangles) for m in self.meshes if m.emissive)
        n += sum(1 for s in self.spheres if s.emissive)
        return n + (1 if self.sun is not None and max(self.sun.irradiance) > 0 else 0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pts = [m.triangles.reshape(-1, 3) for m in self.meshes if len(m.triangles)]
        for s in self.spheres:
            pts.append(np.stack([s.center - s.radius, s.center + s.radius]))
        allp = np.concatenate(pts) if pts else np.zeros((1, 3))
        return allp.min(axis=0), allp.max(axis=0)

    def bounding_radius(self) -> float:
        lo, hi = self.bounds()
        return 0.5 * float(np.linalg.norm(hi - lo))


def _vec3(v: Any, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected 3 finite numbers, got {v!r}")
    return a


def _rotation(axis: np.ndarray, degrees: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    t = math.radians(degrees)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * (k @ k)


@dataclass
class Transform:
    """Scale, then rotate, then translate (docs/scene_format.md)."""
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    translate: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @staticmethod
    def parse(j: Optional[dict], what: str) -> "Transform":
        t = Transform()
        if not j:
            return t
        unknown = set(j) - {"translate", "rotate", "scale"}
        if unknown:
            raise ValueError(f"{what}: unknown keys {sorted(unknown)}")
        if "translate" in j:
            t.translate = _vec3(j["translate"], what + ".translate")
        if "rotate" in j:
            r = j["rotate"]
            t.rotation = _rotation(_vec3(r[:3], what + ".rotate"), float(r[3]))
        if "scale" in j:
            s = j["scale"]
            t.scale = _vec3(s, what + ".scale") if isinstance(s, list) else np.full(3, float(s))
        return t

    def apply(self, p: np.ndarray) -> np.ndarray:
        return (p * self.scale) @ self.rotation.T + self.translate


def parse_obj(path: Path) -> list[tuple[str, np.ndarray, Material, tuple[float, float, float]]]:
    """A Wavefront OBJ with its MTL files: (material name, triangles, material, Ke) per material
    (faces fan-triangulated, as tinyobjloader does for convex polygons)."""
    mtl: dict[str, tuple[Material, tuple[float, float, float]]] = {}

    def read_mtl(file: Path) -> None:
        name = None
        for raw in file.read_text(errors="replace").splitlines():
            tok = raw.split("#", 1)[0].split()
            if not tok:
                continue
            if tok[0] == "newmtl":
                name = " ".join(tok[1:])
                mtl[name] = (Material(), (0.0, 0.0, 0.0))
            elif name is not None and tok[0] in ("Kd", "Ke"):
                rgb = tuple(float(x) for x in (tok[1:4] if len(tok) >= 4 else tok[1:2] * 3))
                m, ke = mtl[name]
                if tok[0] == "Kd":
                    m = Material(albedo=rgb)  # type: ignore[arg-type]
                else:
                    ke = rgb  # type: ignore[assignment]
                mtl[name] = (m, ke)

    verts: list[list[float]] = []
    faces: dict[str, list[tuple[int, int, int]]] = {}
    current = ""
    for raw in path.read_text(errors="replace").splitlines():
        tok = raw.split("#", 1)[0].split()
        if not tok:
            continue
        if tok[0] == "v":
            verts.append([float(x) for x in tok[1:4]])
        elif tok[0] == "f":
            idx = []
            for t in tok[1:]:
                i = int(t.split("/")[0])
                idx.append(i - 1 if i > 0 else len(verts) + i)
            for k in range(1, len(idx) - 1):
                faces.setdefault(current, []).append((idx[0], idx[k], idx[k + 1]))
        elif tok[0] == "usemtl":
            current = " ".join(tok[1:])
        elif tok[0] == "mtllib":
            for name in tok[1:]:
                read_mtl(path.parent / name)
    v = np.asarray(verts, dtype=np.float64)
    out = []
    for name, tris in faces.items():
        m, ke = mtl.get(name, (Material(), (0.0, 0.0, 0.0)))
        out.append((name, v[np.asarray(tris)], m, ke))
    return out


def load_scene(path: Path) -> Scene:
    """The subset of docs/scene_format.md that dlrender renders without --frame (no animation)."""
    root = json.loads(path.read_text())
    if root.get("directlight") != 1:
        raise ValueError(f"{path}: not a directlight version 1 scene")
    cam = root["camera"]
    camera = Camera(position=_vec3(cam["position"], "camera.position"),
                    look_at=_vec3(cam["look_at"], "camera.look_at"),
                    up=_vec3(cam.get("up", [0, 1, 0]), "camera.up"),
                    fov_y=float(cam.get("fov_y", 40.0)),
                    resolution=tuple(cam.get("resolution", [512, 512])))  # type: ignore[arg-type]
    materials: dict[str, Material] = {}
    notes: list[str] = []
    inexact: list[str] = []
    for name, m in (root.get("materials") or {}).items():
        mat = Material(albedo=tuple(m["albedo"]))  # type: ignore[arg-type]
        if "specular" in m and max(m["specular"]) > 0:
            mat.specular = tuple(m["specular"])  # type: ignore[assignment]
            mat.exponent = float(m.get("exponent", 0.0))
        materials[name] = mat
    meshes: list[TriangleShape] = []
    spheres: list[SphereShape] = []
    for i, s in enumerate(root.get("shapes", [])):
        what = f"shapes[{i}]"
        kind = s["type"]
        name = s.get("name", what)
        xf = Transform.parse(s.get("transform"), what + ".transform")
        mat = materials[s["material"]] if "material" in s else Material()
        emission = tuple(float(x) for x in s.get("emission", [0, 0, 0]))
        exponent = float(s.get("emission_exponent", 0.0))
        two_sided = bool(s.get("two_sided", False))
        if kind == "quad":
            c, e1, e2 = (_vec3(s[k], f"{what}.{k}") for k in ("corner", "edge1", "edge2"))
            p = np.stack([c, c + e1, c + e1 + e2, c + e2])
            tris = p[np.array([[0, 1, 2], [0, 2, 3]])]
            meshes.append(TriangleShape(name, xf.apply(tris), mat, emission, two_sided, exponent))  # type: ignore[arg-type]
        elif kind == "triangles":
            p = np.asarray(s["positions"], dtype=np.float64)
            tris = p[np.asarray(s["indices"], dtype=np.int64)]
            meshes.append(TriangleShape(name, xf.apply(tris), mat, emission, two_sided, exponent))  # type: ignore[arg-type]
        elif kind == "sphere":
            center = xf.apply(_vec3(s["center"], what + ".center")[None])[0]
            radius = float(s["radius"]) * abs(float(xf.scale[0]))
            spheres.append(SphereShape(name, center, radius, mat, emission, exponent))  # type: ignore[arg-type]
        elif kind == "obj":
            for mname, tris, omat, ke in parse_obj(path.parent / s["file"]):
                m2 = materials[s["material"]] if "material" in s else omat
                em = emission if "emission" in s else ke
                meshes.append(TriangleShape(f"{name}:{mname}", xf.apply(tris), m2, em,
                                            two_sided, exponent))
        elif kind == "gltf":
            raise Unconvertible(f"{what}: glTF shapes are not converted by this script")
        else:
            raise ValueError(f"{what}.type: unknown shape type {kind!r}")
    # Zero-area emissive triangles are dropped, as dlrender drops them.
    for m in meshes:
        if m.emissive and len(m.triangles):
            a = m.triangles[:, 1] - m.triangles[:, 0]
            b = m.triangles[:, 2] - m.triangles[:, 0]
            keep = np.linalg.norm(np.cross(a, b), axis=1) > 1e-7 * (
                np.sum(a * a, axis=1) + np.sum(b * b, axis=1))
            m.triangles = m.triangles[keep]
    meshes = [m for m in meshes if len(m.triangles)]
    sun = None
    if "sun" in root:
        j = root["sun"]
        d = _vec3(j["direction"], "sun.direction")
        sun = Sun(d / np.linalg.norm(d), tuple(j["irradiance"]),  # type: ignore[arg-type]
                  float(j.get("angular_diameter", 0.53)))
        if max(sun.irradiance) <= 0:
            sun = None
    if "animation" in root:
        notes.append("animation tracks ignored: the static scene, as dlrender renders it "
                     "without --frame")
    # Features Mitsuba 3 cannot express exactly
    for m in [x.material for x in meshes] + [x.material for x in spheres]:  # materials in use
        if m.specular is not None:
            msg = ("normalized Phong lobe (specular/exponent): Mitsuba 3 has no phong BSDF; "
                   "rendered as the Lambertian part only")
            if msg not in inexact:
                inexact.append(msg)
    if any(x.emissive and x.exponent > 0 for x in meshes + spheres):  # type: ignore[operator]
        inexact.append("emission_exponent > 0 (cos^m luminaires): Mitsuba's area emitter is "
                       "Lambertian; rendered with m = 0")
    if any(m.emissive and m.two_sided for m in meshes):
        notes.append("two-sided luminaires: each emissive triangle duplicated with reversed "
                     "winding, the two copies 1e-5 x scene radius apart (Mitsuba's area "
                     "emitter is one-sided)")
    return Scene(path, camera, meshes, spheres, sun, notes, inexact)


# --------------------------------------------------------------------------------------------
# Mitsuba
# --------------------------------------------------------------------------------------------

def find_libllvm() -> Optional[str]:
    """The newest system libLLVM that the installed Dr.Jit can use (None if there is none).

    Checked on Debian 12 (libLLVM-14/15/16 and libllvm19; x86-64 with AVX2, no AVX-512):
    - drjit 1.5.0 (mitsuba 3.9.1) emits llvm.minimum/llvm.maximum for dr.minimum/dr.maximum,
      which X86 instruction selection cannot lower before LLVM 17: LLVM 15 and 16 abort with
      "LLVM ERROR: Cannot select: ... fminimum" (not a CPU-feature problem), 14 is refused;
      Debian 12's libllvm19 (apt-get install libllvm19) works.
    - drjit 1.4.0 (mitsuba 3.9.0) still emits minnum/maxnum: works with LLVM 15 and 16
      (14 is refused: drjit-core 1.4 needs opaque pointers): pip install mitsuba==3.9.0.
    - drjit 1.3.1 (mitsuba 3.8.0) and 0.4.6 (mitsuba 3.5.2) work with LLVM 14, 15 and 16.
    """
    try:
        from importlib.metadata import version
        drjit = tuple(int(x) for x in re.findall(r"\d+", version("drjit"))[:2])
    except Exception:
        drjit = (1, 4)
    need = 17 if drjit >= (1, 5) else 15 if drjit >= (1, 4) else 14
    best: tuple[int, str] | None = None
    for p in glob.glob("/usr/lib/x86_64-linux-gnu/libLLVM*.so*") + glob.glob("/usr/lib/llvm-*/lib/libLLVM*.so*"):
        m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", p)
        if m and (best is None or int(m.group(1)) > best[0]):
            best = (int(m.group(1)), p)
    if not best or best[0] < need:
        print(f"warning: drjit {'.'.join(map(str, drjit))} needs libLLVM >= {need}, found "
              f"{best[1] if best else 'none'}; install Debian's libllvm19, or use mitsuba 3.9.0 (drjit 1.4.0) with LLVM 15/16",
              file=sys.stderr)
        return None
    return best[1]


def import_mitsuba(variant: str, threads: int, jit_cache: Optional[str] = None) -> tuple[Any, Any]:
    if jit_cache is not None:
        # Dr.Jit keeps compiled kernels in $HOME/.drjit; an empty folder makes every first
        # render pay for its LLVM compilation, as a new scene or a new machine would.
        os.environ["DRJIT_CACHE_DIR"] = jit_cache
        # drjit < 1.5 ignores DRJIT_CACHE_DIR and reads $HOME/.drjit once, when the backend
        # starts: point HOME there until the variant is set.
        real_home = os.environ.get("HOME")
        os.environ["HOME"] = jit_cache
    if variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in os.environ:
        lib = find_libllvm()
        if lib:
            os.environ["DRJIT_LIBLLVM_PATH"] = lib
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(variant)
    if jit_cache is not None:
        if real_home is None:
            del os.environ["HOME"]
        else:
            os.environ["HOME"] = real_home
    mi.set_log_level(mi.LogLevel.Warn)
    if variant.startswith("llvm"):
        dr.set_thread_count(threads)  # the nanothread pool that runs every LLVM kernel
    return mi, dr


def orthogonal_spp(spp: int) -> int:
    """The prime square nearest spp (Mitsuba's orthogonal sampler needs p^2 samples)."""
    def is_prime(n: int) -> bool:
        return n > 1 and all(n % k for k in range(2, int(n ** 0.5) + 1))
    primes = [p for p in range(2, 200) if is_prime(p)]
    return min((p * p for p in primes), key=lambda s: (abs(s - spp), s))


class MitsubaBuilder:
    """Builds Mitsuba scene objects for one Scene, with the conversion choices as arguments."""

    def __init__(self, mi: Any, dr: Any, scene: Scene, width: int, height: int, sun_model: str):
        self.mi, self.dr, self.scene = mi, dr, scene
        self.width, self.height = width, height
        self.sun_model = sun_model
        self.radius = scene.bounding_radius()
        lo, hi = scene.bounds()
        self.center = 0.5 * (lo + hi)
        self._bsdfs: dict[tuple, Any] = {}

    def bsdf(self, albedo: Sequence[float]) -> Any:
        """Lambertian on both sides (the format's surfaces reflect on both sides)."""
        key = tuple(float(a) for a in albedo)
        if key not in self._bsdfs:
            self._bsdfs[key] = self.mi.load_dict({
                "type": "twosided",
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(key)}}})
        return self._bsdfs[key]

    def mesh(self, name: str, tris: np.ndarray, albedo: Sequence[float],
             emitter: Optional[Any] = None) -> Any:
        mi = self.mi
        n = len(tris)
        props = mi.Properties()
        props["bsdf"] = self.bsdf(albedo)
        if emitter is not None:
            props["emitter"] = emitter
        # No vertex normals: Mitsuba then uses the face normal (v1 - v0) x (v2 - v0), the
        # format's front side, for the area emitter's one side.
        m = mi.Mesh(name, 3 * n, n, props=props, has_vertex_normals=False,
                    has_vertex_texcoords=False)
        params = mi.traverse(m)
        params["vertex_positions"] = mi.Float(np.ascontiguousarray(tris, dtype=np.float32).reshape(-1))
        params["faces"] = mi.UInt32(np.arange(3 * n, dtype=np.uint32))
        params.update()
        return m

    def area(self, radiance: Sequence[float], weight: Optional[float]) -> Any:
        d: dict[str, Any] = {"type": "area", "radiance": {"type": "rgb", "value": list(radiance)}}
        if weight is not None:
            d["sampling_weight"] = float(weight)
        return self.mi.load_dict(d)

    def sensor(self, sampler: str, spp: int) -> Any:
        mi = self.mi
        c = self.scene.camera
        sdict: dict[str, Any] = {"type": sampler, "sample_count": spp}
        if sampler == "orthogonal":
            sdict["sample_count"] = orthogonal_spp(spp)
        far = max(1e4, 100.0 * (self.radius + float(np.linalg.norm(c.position - self.center))))
        return mi.load_dict({
            "type": "perspective",
            "fov": c.fov_y, "fov_axis": "y",
            "near_clip": 1e-4 * max(self.radius, 1e-3), "far_clip": far,
            "to_world": mi.ScalarTransform4f().look_at(origin=c.position.tolist(),
                                                       target=c.look_at.tolist(),
                                                       up=c.up.tolist()),
            "film": {"type": "hdrfilm", "width": self.width, "height": self.height,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb",
                     "component_format": "float32", "sample_border": False},
            "sampler": sdict,
        })

    def build(self, grouping: str, selection: str, emitted_only: bool = False) -> tuple[Any, dict]:
        """A mi.Scene and a summary: emitter count, mesh count.

        grouping: 'triangle' = one Mitsuba emitter (mesh) per emissive triangle, i.e. per
        dlrender luminaire; 'emission' = all emissive triangles with the same radiance and
        material batched into one mesh (Mitsuba then picks the mesh, then a point by area).
        selection: 'uniform' (Mitsuba's default) or 'power': sampling_weight = luminance of the
        emitter's power, as dlrender's --alpha power. emitted_only: every BSDF black (the pass
        whose image is the directly seen emission, subtracted from the timed render).
        """
        mi = self.mi
        sc = self.scene
        black = (0.0, 0.0, 0.0)
        objects: dict[str, Any] = {"type": "scene"}
        n_emitters = 0

        def weight(power: float) -> Optional[float]:
            return power if selection == "power" else None

        # Non-emissive triangles: one mesh per albedo (emitter-free meshes cost nothing per
        # sample in Mitsuba, so batching them only speeds up loading).
        plain: dict[tuple, list[np.ndarray]] = {}
        emissive: list[tuple[TriangleShape, np.ndarray]] = []
        eps = 1e-5 * self.radius
        for m in sc.meshes:
            if not m.emissive:
                plain.setdefault(m.material.albedo, []).append(m.triangles)
                continue
            sides = [m.triangles]
            if m.two_sided:
                n = np.cross(m.triangles[:, 1] - m.triangles[:, 0], m.triangles[:, 2] - m.triangles[:, 0])
                n /= np.linalg.norm(n, axis=1, keepdims=True)
                front = m.triangles + eps * n[:, None, :]
                back = (m.triangles - eps * n[:, None, :])[:, ::-1, :]  # reversed winding
                sides = [front, back]
            for t in sides:
                emissive.append((m, t))
        for k, (albedo, lst) in enumerate(plain.items()):
            objects[f"plain_{k}"] = self.mesh(f"plain_{k}", np.concatenate(lst),
                                              black if emitted_only else albedo)

        def tri_areas(t: np.ndarray) -> np.ndarray:
            return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

        groups: dict[Any, list[np.ndarray]] = {}
        for j, (m, t) in enumerate(emissive):
            if grouping == "triangle":
                for i in range(len(t)):
                    groups[(j, i)] = [t[i:i + 1]]
            elif grouping == "shape":
                groups[(j,)] = [t]
            else:
                groups.setdefault((m.emission, m.material.albedo), []).append(t)
        for k, (key, lst) in enumerate(groups.items()):
            t = np.concatenate(lst)
            src = emissive[key[0]][0] if grouping in ("triangle", "shape") else None
            emission = src.emission if src is not None else key[0]
            albedo = src.material.albedo if src is not None else key[1]
            power = luminance(emission) * math.pi * float(tri_areas(t).sum())
            objects[f"lum_{k}"] = self.mesh(f"lum_{k}", t, black if emitted_only else albedo,
                                            self.area(emission, weight(power)))
            n_emitters += 1
        for k, s in enumerate(sc.spheres):
            d: dict[str, Any] = {"type": "sphere", "center": s.center.tolist(), "radius": s.radius,
                                 "bsdf": self.bsdf(black if emitted_only else s.material.albedo)}
            if s.emissive:
                power = luminance(s.emission) * math.pi * 4 * math.pi * s.radius ** 2
                d["emitter"] = self.area(s.emission, weight(power))
                n_emitters += 1
            objects[f"sphere_{k}"] = d
        if sc.sun is not None:
            # dlrender's sun "power" for --alpha power: irradiance x the scene's cross-section
            power = luminance(sc.sun.irradiance) * math.pi * self.radius ** 2
            half = math.radians(0.5 * sc.sun.angular_diameter)
            if self.sun_model == "directional" or half == 0.0:
                d = {"type": "directional", "direction": (-sc.sun.direction).tolist(),
                     "irradiance": {"type": "rgb", "value": list(sc.sun.irradiance)}}
                if selection == "power":
                    d["sampling_weight"] = power
                objects["sun"] = d
            else:
                # A far disk subtending the sun's cone, radiance E / (pi sin^2 half) as dlrender's
                # uniform cone: area sampling of a far disk is uniform over the cone.
                dist = 1e3 * max(self.radius, 1.0)
                r = dist * math.tan(half)
                c = self.center + dist * sc.sun.direction
                up = [0.0, 1.0, 0.0] if abs(sc.sun.direction[1]) < 0.9 else [1.0, 0.0, 0.0]
                L = [e / (math.pi * math.sin(half) ** 2) for e in sc.sun.irradiance]
                to_world = mi.ScalarTransform4f().look_at(
                    origin=c.tolist(), target=(c - sc.sun.direction).tolist(), up=up
                ) @ mi.ScalarTransform4f().scale([r, r, 1.0])
                objects["sun"] = {"type": "disk", "to_world": to_world,
                                  "bsdf": self.bsdf(black), "emitter": self.area(L, weight(power))}
            n_emitters += 1
        info = {"emitters": n_emitters, "emissive_meshes": len(groups),
                "plain_meshes": len(plain), "spheres": len(sc.spheres)}
        return mi.load_dict(objects), info


def render_mitsuba(mi: Any, scene: Any, sensor: Any, integrator: Any, seed: int) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    img = mi.render(scene, sensor=sensor, integrator=integrator, seed=seed)
    arr = np.array(img)  # waits for the kernels
    return arr, time.perf_counter() - t0


# --------------------------------------------------------------------------------------------
# Images, dlrender
# --------------------------------------------------------------------------------------------

def read_exr(path: Path, mi: Any = None) -> np.ndarray:
    """RGB float image (H, W, 3), through OpenImageIO if installed, else Mitsuba's Bitmap."""
    try:
        import OpenImageIO as oiio  # type: ignore
        buf = oiio.ImageBuf(str(path))
        return np.asarray(buf.get_pixels(oiio.FLOAT))[..., :3].astype(np.float64)
    except ImportError:
        pass
    if mi is None:
        import mitsuba as mi  # noqa: F811
    return np.array(mi.Bitmap(str(path)), dtype=np.float64)[..., :3]


def dlrender_help(dlrender: Path) -> str:
    return subprocess.run([str(dlrender), "--help"], capture_output=True, text=True).stdout


def alpha_choices(help_text: str) -> list[str]:
    """The --alpha values dlrender's --help names (the option's text, up to the next option)."""
    lines = help_text.splitlines()
    text = ""
    for i, line in enumerate(lines):
        if re.match(r"\s*--alpha\b", line):
            text = line
            for nxt in lines[i + 1:]:
                if re.match(r"\s*-", nxt) or not nxt.strip():
                    break
                text += " " + nxt
            break
    return [a for a in ("uniform", "power", "estimate", "center", "tree")
            if re.search(rf"\b{a}\b", text)]


@dataclass
class DlRun:
    image: np.ndarray
    render_seconds: float
    wall_seconds: float
    stats: dict


def run_dlrender(dlrender: Path, scene: Path, args: Sequence[str], work: Path, *, spp: int,
                 width: int, height: int, threads: int, seed: int, mi: Any = None) -> DlRun:
    out = work / f"dl_{os.getpid()}_{seed}.exr"
    stats = work / f"dl_{os.getpid()}_{seed}.json"
    cmd = [str(dlrender), str(scene), "--spp", str(spp), "--resolution", f"{width}x{height}",
           "--threads", str(threads), "--seed", str(seed), "--no-emitted", "-q",
           "-o", str(out), "--stats-json", str(stats), *args]
    p: Optional[subprocess.CompletedProcess] = None
    wall = 0.0
    failures = 0
    for _ in range(24):
        # The binary may be mid-rebuild (another engineer's build): wait for it to come back.
        if dlrender.exists() and os.access(dlrender, os.X_OK):
            t0 = time.perf_counter()
            try:
                p = subprocess.run(cmd, capture_output=True, text=True)
                wall = time.perf_counter() - t0
                if p.returncode == 0:
                    break
                failures += 1  # a real error fails fast; a half-written binary gets 2 more tries
                if failures >= 3:
                    break
            except OSError:  # ETXTBSY or exec format error while the linker writes it
                p = None
        time.sleep(5)
    if p is None or p.returncode != 0:
        detail = f"({p.returncode}): {p.stderr}" if p is not None else "(could not be started)"
        raise RuntimeError(f"dlrender failed {detail}\n{' '.join(cmd)}")
    st = json.loads(stats.read_text())
    st = st[0] if isinstance(st, list) else st
    img = read_exr(out, mi)
    return DlRun(img, float(st["render_seconds"]), wall, st)


def file_digest(paths: Iterable[Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


REFERENCE_SEEDS = (987654321, 987654322)


def reference_noise(r1: np.ndarray, r2: np.ndarray) -> dict:
    """The noise of the reference (r1 + r2) / 2, from two independent unbiased renders.

    E[(r1 - r2)^2] = v1 + v2 and Var((r1 + r2) / 2) = (v1 + v2) / 4, so MSE(r1, r2) / 4 is an
    unbiased estimate of what the reference's noise adds to every MSE against it, with no
    assumption that the two renders are equally noisy (dlrender's --variance-out is only an
    upper bound with Sobol numbers).

    Its standard error is taken against what this reference's errors e1, e2 (from the truth)
    actually add, mean((e1 + e2)^2) / 4: the estimate mean((e1 - e2)^2) / 4 misses that by
    mean(e1 e2), whose variance per pixel is v1 v2 <= E[(r1 - r2)^4] / 8 (E[d^4] = m4_1 + m4_2 +
    6 v1 v2 and m4 >= v^2, for any distribution). std((r1 - r2)^2 / 4) / sqrt(n) measures only
    the estimate's spread around the expected noise: 1.2-2.5x too small for 9 pairs of 64 spp
    cornell2 renders at 32x32, against a 16384 spp image.
    Pixels are taken as independent, a pixel's three channels as one correlated unit (one sample
    drives all three)."""
    per_pixel = ((r1 - r2) ** 2 / 4).reshape(-1, 3).mean(axis=1)
    # (r1 - r2)^4 / 8 = 2 per_pixel^2
    return {"mse": float(per_pixel.mean()),
            "se": math.sqrt(2 * float(np.mean(per_pixel ** 2)) / per_pixel.size)}


def reference_image(args: argparse.Namespace, scene: Scene, mi: Any) -> tuple[np.ndarray, dict]:
    """The reference and its noise: --reference FILE (noise unknown) or FILE1,FILE2 (averaged),
    else the average of two dlrender renders (--mode per-light at --ref-spp, or union, --alpha
    power at 4x that above 128 luminaires) with different seeds, cached."""
    if args.reference:
        files = [Path(f) for f in args.reference.split(",")]
        imgs = [read_exr(f, mi) for f in files]
        noise = reference_noise(*imgs) if len(imgs) == 2 else None
        return sum(imgs) / len(imgs), {"source": args.reference, "noise": noise}
    mode = args.ref_mode
    if mode == "auto":
        mode = "per-light" if scene.luminaire_count() <= 128 else "union"
    spp = args.ref_spp if mode == "per-light" else 4 * args.ref_spp
    extra = ["--mode", mode] + (["--alpha", "power"] if mode == "union" else [])
    files = [scene.path] + [scene.path.parent / s["file"]
                            for s in json.loads(scene.path.read_text()).get("shapes", []) if "file" in s]
    # Keyed on the scene's files and the settings, not on the dlrender build: a converged
    # per-light image should not depend on it (--refresh-reference renders it again).
    # "_2seeds": a cache of the earlier single-render reference is never taken for this one.
    key = file_digest(files) + f"_{'_'.join(extra[1::2])}_{spp}_{args.width}x{args.height}_2seeds"
    dl = Path(args.dlrender)
    cache = Path(args.cache_dir) / f"ref_{scene.path.stem}_{key}"
    img_paths = [cache / f"ref_seed{seed}.exr" for seed in REFERENCE_SEEDS]
    meta_path = cache / "ref.json"
    if args.refresh_reference or not meta_path.exists():
        cache.mkdir(parents=True, exist_ok=True)
        seconds = []
        for seed, img_path in zip(REFERENCE_SEEDS, img_paths):
            print(f"  reference: dlrender --mode {mode} --spp {spp} --seed {seed} ... ", end="", flush=True)
            run = run_dlrender(dl, scene.path, extra, cache, spp=spp, width=args.width,
                               height=args.height, threads=args.threads, seed=seed, mi=mi)
            # run_dlrender wrote dl_<pid>_<seed>.exr into the cache folder: a fixed name
            Path(run.stats["output"]).replace(img_path)
            seconds.append(run.render_seconds)
            print(f"{run.render_seconds:.1f} s")
        meta = {"source": f"dlrender {' '.join(extra)} --spp {spp} --no-emitted, mean of seeds "
                          + " and ".join(map(str, REFERENCE_SEEDS)),
                "mode": mode, "spp": spp, "seeds": list(REFERENCE_SEEDS),
                "render_seconds": seconds, "digest": key,
                "dlrender_mtime": time.ctime(dl.stat().st_mtime)}
        meta_path.write_text(json.dumps(meta, indent=1))
    meta = json.loads(meta_path.read_text())
    r1, r2 = (read_exr(f, mi) for f in img_paths)
    meta["noise"] = reference_noise(r1, r2)
    meta["cache"] = str(cache)
    return (r1 + r2) / 2, meta


# --------------------------------------------------------------------------------------------
# The benchmark
# --------------------------------------------------------------------------------------------

def mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((a - b) ** 2))


def corrected_mse(raw: float, noise: Optional[dict]) -> tuple[Optional[float], float, bool]:
    """(raw MSE less the reference's noise, the MSE that efficiency uses, whether that MSE is
    only an upper bound). Below 2 standard errors of the noise estimate a method's own error is
    lost in the reference's noise: 2 standard errors then stands for its MSE, so its efficiency
    is a lower bound. Without a noise estimate (one --reference FILE): the raw MSE."""
    if noise is None:
        return None, raw, False
    corrected = raw - noise["mse"]
    floor = 2 * noise["se"]
    return corrected, max(corrected, floor), corrected < floor


@dataclass
class Result:
    engine: str
    config: str
    spp: int
    settings: dict
    seconds: list[float] = field(default_factory=list)
    first_seconds: Optional[float] = None
    wall_seconds: list[float] = field(default_factory=list)
    mses: list[float] = field(default_factory=list)
    means: list[list[float]] = field(default_factory=list)
    mse_unlit_mask: list[float] = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    def med(self) -> float:
        return statistics.median(self.seconds)

    def mse(self) -> float:
        return statistics.fmean(self.mses)

    def efficiency(self, noise: Optional[dict]) -> float:
        return 1.0 / (corrected_mse(self.mse(), noise)[1] * self.med())


def emitter_count(scene: Scene, grouping: str) -> int:
    """Mitsuba emitters from emissive triangles under a grouping (two-sided ones count twice)."""
    em = [m for m in scene.meshes if m.emissive]
    sides = [2 if m.two_sided else 1 for m in em]
    if grouping == "triangle":
        return sum(len(m.triangles) * k for m, k in zip(em, sides))
    if grouping == "shape":
        return sum(sides)
    return len({(m.emission, m.material.albedo) for m in em})


def mitsuba_configs(args: argparse.Namespace, scene: Scene) -> list[tuple[str, str, str, str]]:
    """(strategy, sampler, selection, grouping) combinations to run, without duplicates.

    Each grouping coarsens the one before (triangle -> shape -> emission), so two with the same
    emitter count are the same partition: only the first of them is run."""
    single = scene.luminaire_count() <= 1
    groupings: list[str] = []
    seen: set[int] = set()
    for g in args.groupings:
        n = emitter_count(scene, g)
        if n not in seen:
            seen.add(n)
            groupings.append(g)
    out = []
    for strategy in args.strategies:
        for sampler in args.samplers:
            for selection in (["uniform"] if single else args.selections):
                for grouping in groupings:
                    out.append((strategy, sampler, selection, grouping))
    return out


def dl_configs(args: argparse.Namespace, scene: Scene, help_text: str) -> list[list[str]]:
    """dlrender argument sets to try; each is labelled later by the mode and alpha that its
    --stats-json reports (dlrender's defaults change: --mode auto picks sun+union with a sun)."""
    alphas = alpha_choices(help_text)
    cfgs: list[list[str]] = [[]]
    for a in args.dl_alphas:
        if a in alphas and a in args.dl_alphas:
            cfgs.append(["--alpha", a])
    if "per-light" in args.dl_modes:
        cfgs.append(["--mode", "per-light"])
    if scene.sun is not None:
        for mode in ("union", "sun+union"):
            if mode in args.dl_modes:
                cfgs.append(["--mode", mode])
    if "area" in args.dl_extras and any(m.emissive for m in scene.meshes):
        cfgs.append(["--alpha", "power", "--triangle-sampling", "area"])
    if "spherical" in args.dl_extras and any(m.emissive for m in scene.meshes):
        cfgs.append(["--triangle-sampling", "spherical"])  # the default before 'auto'
    if "independent" in args.dl_extras and "--sampler" in help_text:
        cfgs.append(["--sampler", "independent"])  # the default with PCG32 instead of Sobol
    return cfgs


def dl_label(cfg: list[str], stats: dict) -> tuple[str, tuple]:
    """'dlrender MODE, alpha A[, extra args][ (default)]' and a key for duplicates."""
    mode = stats.get("mode", "?")
    alpha = stats.get("alpha") if mode != "per-light" else None
    rest = [f"{cfg[i]} {cfg[i + 1]}" for i in range(0, len(cfg) - 1, 2)
            if cfg[i] not in ("--mode", "--alpha")]
    label = f"dlrender {mode}" + (f", alpha {alpha}" if alpha else "")
    label += "".join(", " + x.lstrip("-") for x in rest)
    if not cfg:
        label += " (default)"
    return label, (mode, alpha, tuple(rest))


def fmt(x: float) -> str:
    return f"{x:.3g}"


def noise_text(ref: dict) -> str:
    """What the reference's noise adds to every raw MSE, for the tables' headings."""
    noise = ref.get("noise")
    if noise:
        return (f"its noise, MSE(r1, r2) / 4 = {fmt(noise['mse'])} ± {fmt(noise['se'])}, "
                f"adds to every raw MSE and is subtracted in the corrected MSE")
    if ref.get("noise_floor"):  # a results JSON from before the two-seed reference
        return f"its noise at most {fmt(ref['noise_floor'])} by --variance-out, not subtracted"
    return "its noise unknown with one reference file, not subtracted"


def fmt_corrected(row: dict) -> str:
    """The corrected MSE, '< 2 SE' where it is lost in the reference's noise."""
    if row.get("mse_corrected") is None:
        return "n/a"
    if row["mse_in_reference_noise"]:
        return f"< {fmt(2 * row['reference_noise_se'])}"
    return fmt(row["mse_corrected"])


def fmt_efficiency(row: dict) -> str:
    return (">= " if row.get("efficiency_is_lower_bound") else "") + fmt(row["efficiency"])


def fmt_ratio(row: dict) -> str:
    bound = row.get("ratio_to_best_mitsuba_bound")
    if bound == "unknown":
        return "? (both in noise)"
    prefix = {"lower": ">= ", "upper": "<= "}.get(bound or "", "")
    return f"{prefix}{row['ratio_to_best_mitsuba']:.2f}"


def bench_scene(args: argparse.Namespace, path: Path, mi: Any, dr: Any, help_text: str,
                work: Path) -> dict:
    print(f"\n=== {path}")
    load0 = os.getloadavg()
    record: dict[str, Any] = {"scene": str(path), "load_average_start": load0}
    try:
        scene = load_scene(path)
    except Unconvertible as e:
        print(f"  skipped: {e}")
        record["skipped"] = str(e)
        return record
    record["notes"] = scene.notes
    record["inexact"] = scene.inexact
    record["luminaires"] = scene.luminaire_count()
    for n in scene.notes:
        print(f"  note: {n}")
    for n in scene.inexact:
        print(f"  INEXACT: {n}")
    if scene.inexact and not args.allow_inexact:
        print("  skipped: the conversion would change the image (--allow-inexact to run anyway)")
        record["skipped"] = "inexact conversion: " + "; ".join(scene.inexact)
        return record
    if scene.sun is not None:
        record["sun_model"] = ("directional (delta: the sun's %.2f deg cone ignored)" % scene.sun.angular_diameter
                               if args.sun == "directional" or scene.sun.angular_diameter == 0 else
                               "far disk area emitter subtending the sun's %.2f deg cone" % scene.sun.angular_diameter)
        print(f"  sun: {record['sun_model']}")

    ref, ref_meta = reference_image(args, scene, mi)
    record["reference"] = ref_meta
    noise = ref_meta["noise"]
    ref_mean = ref.reshape(-1, 3).mean(axis=0)
    print(f"  reference: {ref_meta['source']}, mean {ref_mean.round(5).tolist()}, "
          f"{noise_text(ref_meta)}")

    builder = MitsubaBuilder(mi, dr, scene, args.width, args.height, args.sun)
    configs = mitsuba_configs(args, scene)
    sensors = {s: builder.sensor(s, args.spp) for s in {c[1] for c in configs}}
    integrators = {k: mi.load_dict({"type": "direct", "emitter_samples": e, "bsdf_samples": b})
                   for k, (e, b) in STRATEGIES.items()}
    results: list[Result] = []
    record["mitsuba_scenes"] = {}
    record["mitsuba_load_seconds"] = {}

    # dlrender probes: a short untimed run of each configuration (warms the page cache too)
    # names it by the mode and alpha it reports, drops duplicates (an explicit flag equal to
    # the default), and leaves out a configuration whose projected render time exceeds
    # --dl-budget (e.g. the O(N) --alpha estimate with thousands of luminaires).
    probe_spp = max(1, args.spp // 16)
    skipped_dl = []
    dls: list[Result] = []
    keys: set[tuple] = set()
    for cfg in dl_configs(args, scene, help_text):
        probe = run_dlrender(Path(args.dlrender), path, cfg, work, spp=probe_spp,
                             width=args.width, height=args.height, threads=args.threads, seed=0,
                             mi=mi)
        label, key = dl_label(cfg, probe.stats)
        if key in keys:
            continue
        keys.add(key)
        projected = probe.render_seconds * args.spp / probe_spp
        if projected > args.dl_budget:
            msg = (f"{label}: skipped, projected {projected:.0f} s per render at {args.spp} spp "
                   f"(> --dl-budget {args.dl_budget:g} s)")
            print("  " + msg)
            skipped_dl.append(msg)
            continue
        dls.append(Result("dlrender", label, args.spp,
                          {"args": cfg, "mode": probe.stats.get("mode"),
                           "alpha": probe.stats.get("alpha"),
                           "shadow_rays_per_sample": probe.stats.get("shadowRays")}))
    if args.dlrender_baseline:
        # Another build's defaults (e.g. the previous commit's), timed in the same repeats.
        probe = run_dlrender(Path(args.dlrender_baseline), path, [], work, spp=probe_spp,
                             width=args.width, height=args.height, threads=args.threads, seed=0,
                             mi=mi)
        label = (f"dlrender {args.baseline_name} {probe.stats.get('mode')}, alpha "
                 f"{probe.stats.get('alpha')} (its default)")
        dls.append(Result("dlrender", label, args.spp,
                          {"args": [], "binary": args.dlrender_baseline,
                           "mode": probe.stats.get("mode"), "alpha": probe.stats.get("alpha")}))
    record["dlrender_skipped"] = skipped_dl

    # Each repeat times every Mitsuba configuration once, then every dlrender configuration
    # once, so that load drift on this shared machine reaches both alike.
    # Only one Mitsuba scene is alive at a time: Dr.Jit dispatches every emitter call over all
    # the live emitters of the process, so a second scene with 4576 emitters alive makes a
    # 49-emitter scene's renders 4x slower (measured on manylights.json). So per repeat and
    # scene variant (grouping, selection): build it, render each configuration once untimed
    # (in the first repeat: the "first" render, with its JIT compile), then once timed; free
    # it; build the emission-only variant, render the emission passes with the same sensors
    # and seeds, subtract, free it.
    variants = list(dict.fromkeys((g, sel) for _, _, sel, g in configs))
    mres: dict[tuple[str, str, str, str], Result] = {}
    emission_mask: Optional[np.ndarray] = None
    for rep in range(args.repeats):
        seed = rep + 1
        for grouping, selection in variants:
            t0 = time.perf_counter()
            msc, info = builder.build(grouping, selection)
            if rep == 0:
                record["mitsuba_load_seconds"][f"{grouping}/{selection}"] = time.perf_counter() - t0
                record["mitsuba_scenes"][f"{grouping}/{selection}"] = info
                print(f"  Mitsuba per-{grouping}, {selection}: {info['emitters']} emitters, built "
                      f"in {time.perf_counter() - t0:.1f} s")
            mine = [c for c in configs if (c[3], c[2]) == (grouping, selection)]
            for c in mine:
                strategy, sampler = c[0], c[1]
                sensor = sensors[sampler]
                if rep == 0:
                    spp = int(sensor.sampler().sample_count())
                    name = f"mitsuba direct {strategy}, {sampler}, {selection}, per-{grouping}"
                    r = Result("mitsuba", name, spp, {"strategy": strategy, "sampler": sampler,
                                                      "selection": selection, "grouping": grouping,
                                                      "emitters": info["emitters"]})
                    mres[c] = r
                    results.append(r)
                    dr.set_flag(dr.JitFlag.KernelHistory, True)
                    dr.kernel_history()
                    _, r.first_seconds = render_mitsuba(mi, msc, sensor, integrators[strategy], 0)
                    hist = dr.kernel_history()
                    dr.set_flag(dr.JitFlag.KernelHistory, False)
                    r.extra["first_kernels"] = len(hist)
                    r.extra["first_compile_ms"] = sum(float(h.get("codegen_time", 0)) +
                                                      float(h.get("backend_time", 0)) for h in hist)
                    r.extra["first_cache_hits"] = sum(1 for h in hist if h.get("cache_hit"))
                else:  # a rebuilt scene: warm up again, untimed
                    render_mitsuba(mi, msc, sensor, integrators[strategy], 0)
            images: dict[tuple, np.ndarray] = {}
            for c in mine:
                img, t = render_mitsuba(mi, msc, sensors[c[1]], integrators[c[0]], seed)
                mres[c].seconds.append(t)
                images[c] = img
            del msc
            gc.collect()
            esc, _ = builder.build(grouping, "uniform", emitted_only=True)
            emitted: dict[str, np.ndarray] = {}
            for c, img in images.items():
                r, sampler = mres[c], c[1]
                if sampler not in emitted:
                    emitted[sampler] = render_mitsuba(mi, esc, sensors[sampler],
                                                      integrators["emitter"], seed)[0]
                em = emitted[sampler]
                refl = img - em
                if emission_mask is None:
                    emission_mask = np.any(em > 0, axis=2)
                r.mses.append(mse(refl, ref))
                r.means.append(refl.reshape(-1, 3).mean(axis=0).tolist())
                keep = ~emission_mask
                r.mse_unlit_mask.append(float(np.mean((img[keep] - ref[keep]) ** 2)))
                if rep == 0 and c == configs[0]:
                    r.extra["orientation_mse"] = {"as is": mse(refl, ref),
                                                  "flipped left-right": mse(refl[:, ::-1], ref),
                                                  "flipped up-down": mse(refl[::-1], ref)}
            del esc, images, emitted
            gc.collect()
        # One untimed render first: the first dlrender process after Mitsuba's renders ran up to
        # 1.2x slower than the same one later in the repeat (Dr.Jit's threads winding down), which
        # biased whichever configuration came first (sunroom's default, three runs in a row).
        if dls:
            run_dlrender(Path(dls[0].settings.get("binary", args.dlrender)), path, dls[0].settings["args"], work,
                         spp=args.spp, width=args.width, height=args.height, threads=args.threads,
                         seed=seed, mi=mi)
        for r in dls:
            binary = Path(r.settings.get("binary", args.dlrender))
            run = run_dlrender(binary, path, r.settings["args"], work, spp=args.spp,
                               width=args.width, height=args.height, threads=args.threads,
                               seed=seed, mi=mi)
            r.seconds.append(run.render_seconds)
            r.wall_seconds.append(run.wall_seconds)
            r.mses.append(mse(run.image, ref))
            r.means.append(run.image.reshape(-1, 3).mean(axis=0).tolist())
        print(f"  repeat {rep + 1}/{args.repeats} done (load {os.getloadavg()[0]:.2f})")
    results += dls

    def efficiency(r: Result) -> float:
        return r.efficiency(noise)

    best_mi = max((r for r in results if r.engine == "mitsuba"), key=efficiency)
    best_eff = best_mi.efficiency(noise)
    best_bounded = corrected_mse(best_mi.mse(), noise)[2]
    n_pix = args.width * args.height
    rows = []
    for r in sorted(results, key=efficiency, reverse=True):
        corrected, _, bounded = corrected_mse(r.mse(), noise)
        # A bounded efficiency is a lower bound, so is its ratio to an unbounded best, and the
        # best's being bounded makes the ratio an upper bound; both bounded: unknown.
        ratio_bound = (None if r is best_mi or not (bounded or best_bounded) else
                       "unknown" if bounded and best_bounded else "lower" if bounded else "upper")
        mean = np.mean(np.asarray(r.means), axis=0)
        rel = float(np.mean(mean) / np.mean(ref_mean) - 1.0)
        # standard error of the image mean: pixels taken as independent, a pixel's three
        # channels as fully correlated (one sample drives all three)
        se = math.sqrt(r.mse() / n_pix) / float(np.mean(ref_mean)) / math.sqrt(len(r.mses))
        rows.append({
            "engine": r.engine, "config": r.config, "spp": r.spp, "settings": r.settings,
            "seconds": r.seconds, "seconds_min": min(r.seconds), "seconds_median": r.med(),
            "seconds_max": max(r.seconds), "first_seconds": r.first_seconds,
            "process_wall_seconds": r.wall_seconds or None,
            "first_or_process_seconds": (r.first_seconds if r.engine == "mitsuba"
                                         else statistics.median(r.wall_seconds)),
            "mse_per_repeat": r.mses, "mse": r.mse(), "mse_corrected": corrected,
            "reference_noise": noise["mse"] if noise else None,
            "reference_noise_se": noise["se"] if noise else None,
            "mse_in_reference_noise": bounded,
            "mse_outside_directly_seen_emitters": statistics.fmean(r.mse_unlit_mask) if r.mse_unlit_mask else None,
            "mean_rgb": mean.tolist(), "mean_rel_diff": rel, "mean_rel_se": se,
            "efficiency": r.efficiency(noise), "efficiency_is_lower_bound": bounded,
            "ratio_to_best_mitsuba": r.efficiency(noise) / best_eff,
            "ratio_to_best_mitsuba_bound": ratio_bound,
            **({"extra": r.extra} if r.extra else {}),
        })
    record["results"] = rows
    record["best_mitsuba"] = best_mi.config
    record["load_average_end"] = os.getloadavg()
    print_table(record, args)
    return record


def print_table(record: dict, args: argparse.Namespace) -> None:
    print(f"\n{record['scene']}: {args.width}x{args.height}, {args.threads} threads, "
          f"{args.repeats} repeats, reference {record['reference']['source']} "
          f"({noise_text(record['reference'])}); "
          f"load {record['load_average_start'][0]:.2f} -> {record['load_average_end'][0]:.2f}")
    orient = next((r["extra"]["orientation_mse"] for r in record["results"]
                   if "orientation_mse" in r.get("extra", {})), None)
    if orient:
        print("  orientation check (MSE of the first Mitsuba image vs the reference): "
              + ", ".join(f"{k} {fmt(v)}" for k, v in orient.items()))
    print("  first/proc s: Mitsuba's first render (tracing + LLVM compile or kernel cache); "
          "dlrender's whole process (load + render + write), median")
    head = ("configuration", "spp", "s min", "s median", "s max", "first/proc s", "raw MSE",
            "corrected MSE", "mean diff", "efficiency", "vs best Mitsuba")
    lines = [head]
    for r in record["results"]:
        lines.append((r["config"], str(r["spp"]), f"{r['seconds_min']:.3f}", f"{r['seconds_median']:.3f}",
                      f"{r['seconds_max']:.3f}", f"{r['first_or_process_seconds']:.3f}", fmt(r["mse"]),
                      fmt_corrected(r), f"{100 * r['mean_rel_diff']:+.2f}% ±{200 * r['mean_rel_se']:.2f}",
                      fmt_efficiency(r), fmt_ratio(r)))
    widths = [max(len(l[i]) for l in lines) for i in range(len(head))]
    for k, l in enumerate(lines):
        print("  " + " | ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(l, widths))))
        if k == 0:
            print("  " + "-+-".join("-" * w for w in widths))


def parse_list(text: str, allowed: Sequence[str], what: str) -> list[str]:
    items = [x.strip() for x in text.split(",") if x.strip()]
    for x in items:
        if x not in allowed:
            raise argparse.ArgumentTypeError(f"{what}: {x!r} is not one of {', '.join(allowed)}")
    return items


def markdown_summary(out: dict) -> str:
    """Condensed tables for a README: Mitsuba's best configuration per sampler, Mitsuba's
    defaults (independent, uniform, MIS), and every dlrender configuration."""
    text = []
    for rec in out["scenes"]:
        if "results" not in rec:
            text.append(f"**{rec['scene']}**: skipped ({rec.get('skipped')})\n")
            continue
        st = out["settings"]
        ref = rec["reference"]
        text.append(f"**{rec['scene']}** ({rec['luminaires']} luminaires; {st['resolution']}, "
                    f"{st['threads']} threads, {st['repeats']} repeats; reference "
                    f"`{ref['source']}`: {noise_text(ref)}; load average {rec['load_average_start'][0]:.1f} at the start, "
                    f"{rec['load_average_end'][0]:.1f} at the end)\n")
        rows = rec["results"]
        keep = []
        for sampler in SAMPLERS:
            cand = [r for r in rows if r["engine"] == "mitsuba" and r["settings"]["sampler"] == sampler]
            if cand:
                keep.append(max(cand, key=lambda r: r["efficiency"]))
        default = [r for r in rows if r["engine"] == "mitsuba" and r["settings"]["sampler"] == "independent"
                   and r["settings"]["selection"] == "uniform" and r["settings"]["strategy"] == "mis"
                   and r["settings"]["grouping"] == "triangle"]
        keep += [r for r in default if r not in keep]
        keep += [r for r in rows if r["engine"] == "dlrender"]
        keep.sort(key=lambda r: r["efficiency"], reverse=True)
        text.append("| configuration | spp | s (min / median / max) | first / process s | raw MSE | "
                    "corrected MSE | mean vs ref | 1/(MSE s) | vs best Mitsuba |")
        text.append("|---|---|---|---|---|---|---|---|---|")
        for r in keep:
            name = r["config"]
            if r in default:
                name += " (Mitsuba's defaults)"
            text.append(f"| {name} | {r['spp']} | {r['seconds_min']:.3f} / {r['seconds_median']:.3f} / "
                        f"{r['seconds_max']:.3f} | {r['first_or_process_seconds']:.2f} | {fmt(r['mse'])} | "
                        f"{fmt_corrected(r)} | {100 * r['mean_rel_diff']:+.2f} % ± {200 * r['mean_rel_se']:.2f} | "
                        f"{fmt_efficiency(r)} | {fmt_ratio(r)} |")
        if ref.get("noise"):
            text.append(f"\n1/(MSE s) and the ratio use the corrected MSE; `< {fmt(2 * ref['noise']['se'])}` "
                        "(2 standard errors of the noise estimate) stands in for one lost in the "
                        "reference's noise, making the efficiency a lower bound (`>=`) and the "
                        "ratio a bound (`>=`, `<=`).")
        for msg in rec.get("dlrender_skipped", []):
            text.append(f"\n- {msg}")
        text.append("")
    return "\n".join(text) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenes", nargs="*", type=Path, help="scene JSON files")
    p.add_argument("-o", "--output", type=Path, help="results JSON")
    p.add_argument("--markdown", type=Path,
                   help="also write condensed markdown tables (best Mitsuba configuration per "
                        "sampler, Mitsuba's defaults, every dlrender configuration)")
    p.add_argument("--from-json", type=Path,
                   help="render nothing: print and --markdown the tables of an earlier results JSON")
    p.add_argument("--spp", type=int, default=64,
                   help="samples per pixel (orthogonal uses the nearest prime square; Mitsuba's "
                        "samplers may round it: the table shows the count used)")
    p.add_argument("--resolution", default="128x128", help="WxH (default 128x128)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--jit-cache", choices=("cold", "warm"), default="cold",
                   help="cold: an empty Dr.Jit kernel cache, so that each configuration's first "
                        "render includes its LLVM compilation; warm: $HOME/.drjit as it is")
    p.add_argument("--variant", default="llvm_ad_rgb", help="Mitsuba variant (scalar_rgb is slow)")
    p.add_argument("--samplers", type=lambda s: parse_list(s, SAMPLERS, "--samplers"),
                   default=list(SAMPLERS))
    p.add_argument("--strategies", type=lambda s: parse_list(s, list(STRATEGIES), "--strategies"),
                   default=list(STRATEGIES), help="emitter (emitter sampling only), mis")
    p.add_argument("--selections", type=lambda s: parse_list(s, SELECTIONS, "--selections"),
                   default=list(SELECTIONS), help="Mitsuba's emitter choice: uniform, power")
    p.add_argument("--groupings", type=lambda s: parse_list(s, GROUPINGS + ("shape",), "--groupings"),
                   default=list(GROUPINGS),
                   help="emissive triangles as Mitsuba emitters: triangle (one each), emission "
                        "(one mesh per radiance), shape (one mesh per scene shape)")
    p.add_argument("--sun", choices=("disk", "directional"), default="disk",
                   help="the sun with angular_diameter > 0: a far disk area emitter (its cone) "
                        "or Mitsuba's delta directional emitter")
    p.add_argument("--dlrender", default=str(DEFAULT_DLRENDER))
    p.add_argument("--dlrender-baseline",
                   help="another dlrender binary (e.g. the previous commit's build) whose defaults "
                        "are timed in the same repeats, for a before/after ratio")
    p.add_argument("--baseline-name", default="baseline", help="its label in the tables")
    p.add_argument("--dl-alphas", type=lambda s: s.split(","), default=["estimate", "tree", "power", "uniform"],
                   help="dlrender --alpha values besides the default (those --help lists)")
    p.add_argument("--dl-modes", type=lambda s: s.split(","), default=["per-light", "union", "sun+union"],
                   help="dlrender --mode values besides the default (union and sun+union only "
                        "for scenes with a sun)")
    p.add_argument("--dl-extras", type=lambda s: s.split(","), default=["area", "spherical", "independent"],
                   help="'area': also dlrender --alpha power --triangle-sampling area; "
                        "'spherical': also the default with --triangle-sampling spherical; "
                        "'independent': also the default with --sampler independent")
    p.add_argument("--dl-budget", type=float, default=60.0,
                   help="leave out dlrender configurations projected to take longer than this "
                        "many seconds per render")
    p.add_argument("--reference",
                   help="reference EXR (one scene only) instead of rendering it; FILE1,FILE2: two "
                        "independent renders, averaged, their noise estimated and subtracted")
    p.add_argument("--ref-mode", choices=("auto", "per-light", "union"), default="auto",
                   help="auto: per-light up to 128 luminaires, else union (--alpha power, "
                        "O(log N) per sample) at 4x --ref-spp")
    p.add_argument("--ref-spp", type=int, default=1024)
    p.add_argument("--refresh-reference", action="store_true",
                   help="render the reference again even if the cache has it")
    p.add_argument("--cache-dir", default=os.path.join(tempfile.gettempdir(), "mitsuba_compare"),
                   help="where references are kept between runs")
    p.add_argument("--allow-inexact", action="store_true",
                   help="run scenes whose conversion changes the image (Phong lobes, cos^m)")
    args = p.parse_args(argv)
    args.width, args.height = (int(x) for x in args.resolution.lower().split("x"))
    if args.from_json:
        old = json.loads(args.from_json.read_text())
        for rec in old["scenes"]:
            if "results" in rec:
                print_table(rec, argparse.Namespace(**{**old["settings"], **{
                    "width": old["settings"]["width"], "height": old["settings"]["height"]}}))
        if args.markdown:
            args.markdown.write_text(markdown_summary(old))
            print(f"wrote {args.markdown}")
        return 0
    if not args.scenes or not args.output:
        p.error("scenes and -o are required (unless --from-json)")
    if args.reference and len(args.scenes) != 1:
        p.error("--reference needs exactly one scene")
    if args.reference:
        refs = args.reference.split(",")
        if len(refs) > 2:
            p.error("--reference: one EXR, or two independent renders as FILE1,FILE2")
        for f in refs:
            if not Path(f).is_file():
                p.error(f"--reference: no file {f}")

    cold_cache = tempfile.mkdtemp(prefix="drjit_cache_") if args.jit_cache == "cold" else None
    mi, dr = import_mitsuba(args.variant, args.threads, cold_cache)
    help_text = dlrender_help(Path(args.dlrender))
    Path(args.cache_dir).mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="mitsuba_compare_"))
    out: dict[str, Any] = {
        "mitsuba": mi.__version__, "drjit": dr.__version__, "variant": args.variant,
        "libllvm": os.environ.get("DRJIT_LIBLLVM_PATH"), "jit_cache": args.jit_cache,
        "dlrender": args.dlrender, "dlrender_alpha_choices": alpha_choices(help_text),
        "mitsuba_emitter_selection": "uniform (default) and power: per-emitter sampling_weight, "
                                     "a DiscreteDistribution over emitters (Mitsuba >= 3.5)",
        "settings": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()
                     if k not in ("scenes", "output")},
        "cpu_count": os.cpu_count(), "scenes": [],
    }
    try:
        for s in args.scenes:
            out["scenes"].append(bench_scene(args, s, mi, dr, help_text, work))
            args.output.parent.mkdir(parents=True, exist_ok=True)
            args.output.write_text(json.dumps(out, indent=1))
    finally:
        shutil.rmtree(work, ignore_errors=True)
        if cold_cache:
            shutil.rmtree(cold_cache, ignore_errors=True)
    print(f"\nwrote {args.output}")
    if args.markdown:
        args.markdown.write_text(markdown_summary(out))
        print(f"wrote {args.markdown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
