#!/usr/bin/env python3
"""Writes the glTF seeds of fuzz_gltf (the repository's scenes have no glTF): small files that
reach each part of the importer: an emissive triangle with a camera and a sun, node animations
with every interpolation, an external buffer, a GLB, a strided accessor and a sparse one.

    python3 fuzz/seeds/make_gltf_seeds.py   # rewrites fuzz/seeds/fuzz_gltf/
"""
import base64
import json
import pathlib
import struct

OUT = pathlib.Path(__file__).resolve().parent / "fuzz_gltf"
SEPARATOR = b"\n%%FILE%%\n"  # fuzz_support.h: the main file, then the side file (scene.bin)


def pad4(b: bytes) -> bytes:
    return b + b"\0" * (-len(b) % 4)


def triangle_model(uri: str | None, blob: bytes) -> dict:
    """An emissive, double-sided triangle under a node, a camera, a directional light."""
    buffer = {"byteLength": len(blob)}
    if uri is not None:
        buffer["uri"] = uri
    return {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_emissive_strength"],
        "buffers": [buffer],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.5, 0.2, 1]},
                       "emissiveFactor": [1, 1, 1], "doubleSided": True,
                       "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4}}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1,
                                    "material": 0, "mode": 4}]}],
        "cameras": [{"type": "perspective",
                     "perspective": {"yfov": 0.8, "znear": 0.01, "aspectRatio": 1.5}}],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "directional", "color": [1, 0.9, 0.8], "intensity": 3}]}},
        "nodes": [{"mesh": 0, "translation": [0, 0, -2], "scale": [2, 2, 2]},
                  {"camera": 0, "translation": [0, 0, 3]},
                  {"rotation": [-0.3826834, 0, 0, 0.9238795],
                   "extensions": {"KHR_lights_punctual": {"light": 0}}},
                  {"children": [0], "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.5, 0, 0, 1]}],
        "scenes": [{"nodes": [3, 1, 2]}],
        "scene": 0,
    }


def triangle_blob() -> bytes:
    positions = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
    indices = struct.pack("<3H", 0, 1, 2)
    return pad4(positions + indices)


def data_uri(blob: bytes) -> str:
    return "data:application/octet-stream;base64," + base64.b64encode(blob).decode()


def animated_model() -> dict:
    """The triangle's node animated: LINEAR translation, STEP scale, CUBICSPLINE rotation."""
    blob = triangle_blob()
    times = struct.pack("<2f", 0, 1)
    translations = struct.pack("<6f", 0, 0, 0, 0, 1, 0)
    scales = struct.pack("<6f", 1, 1, 1, 2, 2, 2)
    # CUBICSPLINE: in-tangent, value, out-tangent per key
    rotations = struct.pack("<24f", 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0,
                            0, 0, 0, 0, 0, 0.7071068, 0, 0.7071068, 0, 0, 0, 0)
    start = len(blob)
    parts = [times, translations, scales, rotations]
    views, offset = [], start
    for p in parts:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(p)})
        offset += len(p)
    blob += b"".join(parts)
    model = triangle_model(data_uri(blob), blob)
    model["bufferViews"] += views
    model["accessors"] += [
        {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
        {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"},
        {"bufferView": 4, "componentType": 5126, "count": 2, "type": "VEC3"},
        {"bufferView": 5, "componentType": 5126, "count": 6, "type": "VEC4"}]
    model["animations"] = [{
        "samplers": [{"input": 2, "output": 3, "interpolation": "LINEAR"},
                     {"input": 2, "output": 4, "interpolation": "STEP"},
                     {"input": 2, "output": 5, "interpolation": "CUBICSPLINE"}],
        "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}},
                     {"sampler": 1, "target": {"node": 0, "path": "scale"}},
                     {"sampler": 2, "target": {"node": 1, "path": "rotation"}}]}]
    return model


def strided_model(sparse: bool) -> dict:
    """Positions interleaved with a pad (byteStride 16), uint8 indices; with `sparse`, a sparse
    accessor replacing a position (which the importer refuses)."""
    positions = b"".join(struct.pack("<4f", *p, 0) for p in [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    indices = pad4(struct.pack("<3B", 0, 1, 2))
    sparse_idx = pad4(struct.pack("<H", 2))
    sparse_val = struct.pack("<3f", 0, 2, 0)
    blob = positions + indices + sparse_idx + sparse_val
    model = triangle_model(data_uri(blob), blob)
    model["bufferViews"] = [
        {"buffer": 0, "byteOffset": 0, "byteLength": 48, "byteStride": 16},
        {"buffer": 0, "byteOffset": 48, "byteLength": 3},
        {"buffer": 0, "byteOffset": 52, "byteLength": 2},
        {"buffer": 0, "byteOffset": 56, "byteLength": 12}]
    model["accessors"] = [
        {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
        {"bufferView": 1, "componentType": 5121, "count": 3, "type": "SCALAR"}]
    if sparse:
        model["accessors"][0]["sparse"] = {
            "count": 1, "indices": {"bufferView": 2, "componentType": 5123}, "values": {"bufferView": 3}}
    return model


def glb(model: dict, blob: bytes) -> bytes:
    text = json.dumps(model, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(blob), b"BIN\0") + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def main() -> None:
    OUT.mkdir(exist_ok=True)
    blob = triangle_blob()
    seeds = {
        "triangle.gltf": json.dumps(triangle_model(data_uri(blob), blob)).encode(),
        "animated.gltf": json.dumps(animated_model()).encode(),
        "strided.gltf": json.dumps(strided_model(sparse=False)).encode(),
        "sparse.gltf": json.dumps(strided_model(sparse=True)).encode(),
        "external_buffer.gltf": json.dumps(triangle_model("scene.bin", blob)).encode() + SEPARATOR + blob,
        "triangle.glb": glb(triangle_model(None, blob), blob),
    }
    for name, data in seeds.items():
        (OUT / name).write_bytes(data)


if __name__ == "__main__":
    main()
