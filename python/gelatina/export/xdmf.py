"""XDMF for ParaView and VisIt without copying the recording: an ``.xdmf`` file (XML) whose
datasets are the recording's own, read in place through HDF5 hyperslabs.

The tets are stored once (``/mesh/tets``); each frame is a grid of the temporal collection whose
geometry is frame k of ``/frames/positions`` (F, n, 3), with the frame's velocities (node vector,
when stored), strain energy density (cell scalar, when stored), each tet's body and material
(cell scalars) and the contact force on each vertex (node vector). Two things are not in the
recording in a form XDMF reads, and are written to ``<stem>.xdmf.h5`` beside the ``.xdmf``: each
tet's body (k,), and the contact forces, which the recording stores sparse (the contacts in force
at each frame), densely as (F, n, 3) float32 when the run had contacts.

The recording is named relative to the ``.xdmf`` file: keep the two together (or in the same
relative places) when moving them.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

from gelatina.recording import Recording

__all__ = ["write"]


def write(recording: Recording, path: Path, *, surface: str = "render") -> list[Path]:
    """Writes ``path`` (``.xdmf``) and ``<stem>.xdmf.h5``. `surface` is accepted for the
    exporters' common signature; XDMF holds the tets."""
    if recording.path is None:
        from gelatina.errors import GelatinaError

        raise GelatinaError("an XDMF file reads the recording in place: export a recording read from a file")
    path = path.with_suffix(".xdmf")
    path.parent.mkdir(parents=True, exist_ok=True)
    source = Path(os.path.relpath(Path(recording.path).resolve(), path.parent.resolve())).as_posix()
    frames, n = recording.frame_count, recording.rest_positions.shape[0]
    k = recording.tets.shape[0]
    extra, has_contacts = _extra(recording, path)
    grids = []
    for f in range(frames):
        attributes = [
            _attribute("material", "Cell", "Scalar", _whole(source, "/mesh/tet_material", (k,), "Int", 8)),
            _attribute("body", "Cell", "Scalar", _whole(extra.name, "/body", (k,), "Int", 8)),
        ]
        if recording.velocities is not None:
            attributes.append(
                _attribute("velocity", "Node", "Vector", _slab(source, "/frames/velocities", f, (frames, n, 3), 8))
            )
        if recording.energy_density is not None:
            attributes.append(
                _attribute(
                    "strain_energy_density",
                    "Cell",
                    "Scalar",
                    _slab(source, "/frames/energy_density", f, (frames, k), 4),
                )
            )
        if has_contacts:
            attributes.append(
                _attribute(
                    "contact_force", "Node", "Vector", _slab(extra.name, "/contact_forces", f, (frames, n, 3), 4)
                )
            )
        topology = (
            f'<Topology TopologyType="Tetrahedron" NumberOfElements="{k}">'
            + _whole(source, "/mesh/tets", (k, 4), "Int", 8)
            + "</Topology>"
        )
        grids.append(
            f'<Grid Name="frame {f}" GridType="Uniform"><Time Value="{recording.times[f]:.17g}"/>'
            + topology
            + '<Geometry GeometryType="XYZ">'
            + _slab(source, "/frames/positions", f, (frames, n, 3), 8)
            + "</Geometry>"
            + "".join(attributes)
            + "</Grid>"
        )
    path.write_text(
        '<?xml version="1.0"?>\n<Xdmf Version="2.0">\n<Domain>\n'
        '<Grid Name="gelatina" GridType="Collection" CollectionType="Temporal">\n'
        + "\n".join(grids)
        + "\n</Grid>\n</Domain>\n</Xdmf>\n",
        encoding="utf-8",
    )
    return [path, extra]


def _whole(file: str, dataset: str, shape: tuple[int, ...], kind: str, precision: int) -> str:
    dims = " ".join(map(str, shape))
    return (
        f'<DataItem Format="HDF" NumberType="{kind}" Precision="{precision}" Dimensions="{dims}">'
        f"{_escaped(file)}:{dataset}</DataItem>"
    )


def _slab(file: str, dataset: str, frame: int, shape: tuple[int, ...], precision: int) -> str:
    """Frame `frame` of a dataset (F, …): start, stride and count of the hyperslab, then the
    whole dataset it is cut from."""
    rest = shape[1:]
    start = " ".join(map(str, (frame, *[0] * len(rest))))
    stride = " ".join(["1"] * len(shape))
    count = " ".join(map(str, (1, *rest)))
    return (
        f'<DataItem ItemType="HyperSlab" Dimensions="{" ".join(map(str, rest))}">'
        f'<DataItem Dimensions="3 {len(shape)}" Format="XML">{start} {stride} {count}</DataItem>'
        + _whole(file, dataset, shape, "Float", precision)
        + "</DataItem>"
    )


def _attribute(name: str, center: str, kind: str, item: str) -> str:
    return f'<Attribute Name={quoteattr(name)} Center="{center}" AttributeType="{kind}">{item}</Attribute>'


def _escaped(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _extra(recording: Recording, path: Path) -> tuple[Path, bool]:
    """``<stem>.xdmf.h5``: each tet's body, and (when a frame had contacts) the contact force on
    each vertex at each frame [N], (F, n, 3) float32. Returns it and whether it has the forces."""
    frames, n = recording.frame_count, recording.rest_positions.shape[0]
    body = np.zeros(recording.tets.shape[0], np.int64)
    for i, b in enumerate(recording.bodies):
        body[b.tet_start : b.tet_start + b.tet_count] = i
    has_contacts = any(recording.contact_forces(f)[0].size for f in range(frames))
    out = path.with_name(f"{path.stem}.xdmf.h5")
    with h5py.File(out, "w") as f:
        f.create_dataset("body", data=body)
        if has_contacts:
            data = f.create_dataset("contact_forces", (frames, n, 3), np.float32, chunks=(1, n, 3), compression="gzip")
            for k in range(frames):
                vertices, forces = recording.contact_forces(k)
                dense = np.zeros((n, 3), np.float64)
                np.add.at(dense, vertices, forces)
                data[k] = dense
    return out, has_contacts
