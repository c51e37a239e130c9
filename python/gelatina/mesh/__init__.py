"""Tetrahedral meshes: primitives, import, tetrahedralization of surfaces, quality, validation,
surfaces, transforms and gluing.

Shapes: ``vertices`` is (n, 3) float64 in metres, ``tets`` is (k, 4) int64 of vertex indices.
"""

from gelatina.mesh.embedding import Embedding, embed
from gelatina.mesh.quality import MeshQuality, quality
from gelatina.mesh.reading import load, read_surface
from gelatina.mesh.surface_check import SurfaceError, SurfaceReport, repair_surface
from gelatina.mesh.tet_mesh import Surface, TetMesh, TriangleSurface, box, glue, merge, single_tet, torus
from gelatina.mesh.tetrahedralize import SurfaceWarning, tetrahedralize
from gelatina.mesh.usd import read_usd_tet_meshes

__all__ = [
    "Embedding",
    "MeshQuality",
    "Surface",
    "SurfaceError",
    "SurfaceReport",
    "SurfaceWarning",
    "TetMesh",
    "TriangleSurface",
    "box",
    "embed",
    "glue",
    "load",
    "merge",
    "quality",
    "read_surface",
    "read_usd_tet_meshes",
    "repair_surface",
    "single_tet",
    "tetrahedralize",
    "torus",
]
