"""glTF binary (.glb, pygltflib): one mesh per body (its render surface, or its simulation
surface with ``surface="simulation"``) whose animation is a morph target per frame,
driven by a weights track (one-hot per frame, linear in between), which standard viewers play."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gelatina.export import require
from gelatina.export.surfaces import body_surfaces
from gelatina.recording import Recording

__all__ = ["write"]

#: glTF enums used here.
FLOAT, UNSIGNED_INT = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def write(recording: Recording, path: Path, *, surface: str = "render") -> list[Path]:
    """Writes a .glb."""
    g: Any = require("pygltflib", "pygltflib")
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = bytearray()
    views: list[Any] = []
    accessors: list[Any] = []

    def add(data: np.ndarray, component: int, kind: str, target: int | None, minmax: bool = False) -> int:
        offset = len(blob)
        blob.extend(data.tobytes())
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append(g.BufferView(buffer=0, byteOffset=offset, byteLength=data.nbytes, target=target))
        acc = g.Accessor(bufferView=len(views) - 1, componentType=component, count=len(data), type=kind)
        if minmax:
            acc.min = data.min(axis=0).tolist() if data.ndim > 1 else [float(data.min())]
            acc.max = data.max(axis=0).tolist() if data.ndim > 1 else [float(data.max())]
        accessors.append(acc)
        return len(accessors) - 1

    frames = recording.frame_count
    times = recording.times.astype(np.float32)
    meshes, nodes, animations = [], [], []
    samplers, channels = [], []
    time_accessor = add(times, FLOAT, "SCALAR", None, minmax=True)
    for s in body_surfaces(recording, surface):
        positions = s.positions.astype(np.float32)
        base = positions[0]
        indices = add(s.faces.astype(np.uint32).ravel(), UNSIGNED_INT, "SCALAR", ELEMENT_ARRAY_BUFFER)
        base_accessor = add(base, FLOAT, "VEC3", ARRAY_BUFFER, minmax=True)
        targets = [
            {"POSITION": add(positions[k] - base, FLOAT, "VEC3", ARRAY_BUFFER, minmax=True)} for k in range(frames)
        ]
        primitive = g.Primitive(attributes=g.Attributes(POSITION=base_accessor), indices=indices, targets=targets)
        meshes.append(g.Mesh(name=s.name, primitives=[primitive], weights=[0.0] * frames))
        nodes.append(g.Node(name=s.name, mesh=len(meshes) - 1))
        weights = add(np.eye(frames, dtype=np.float32).ravel(), FLOAT, "SCALAR", None)
        samplers.append(g.AnimationSampler(input=time_accessor, output=weights, interpolation="LINEAR"))
        channels.append(
            g.AnimationChannel(
                sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=len(nodes) - 1, path="weights")
            )
        )
    animations.append(g.Animation(name="gelatina", samplers=samplers, channels=channels))
    gltf = g.GLTF2(
        asset=g.Asset(generator="gelatina", version="2.0"),
        scene=0,
        scenes=[g.Scene(nodes=list(range(len(nodes))))],
        nodes=nodes,
        meshes=meshes,
        accessors=accessors,
        bufferViews=views,
        buffers=[g.Buffer(byteLength=len(blob))],
        animations=animations,
    )
    gltf.set_binary_blob(bytes(blob))
    gltf.save_binary(str(path))
    return [path]
