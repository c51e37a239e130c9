"""gelatina — dynamic animation of elastic solid bodies made of linear tetrahedra.

>>> import gelatina as gel
>>> scene = gel.Scene(gravity=(0, 0, -9.81))
>>> torus = scene.add_body(gel.mesh.torus(), gel.Material(young=1e5, poisson=0.3), name="torus")
>>> scene.pin(torus, vertices=[0])
>>> rec = scene.simulate(duration=0.1, fps=30)
>>> rec.positions.shape
(4, 180, 3)
"""

from gelatina import collision, mesh, specs
from gelatina import selection as select
from gelatina._core import __version__
from gelatina.errors import DamagedRecordingError, GelatinaError, RecordingError, SceneError
from gelatina.material import Material
from gelatina.model import Model
from gelatina.recording import Recording, load
from gelatina.scene import Scene
from gelatina.settings import CollisionParameters, ContactResponse, RunSettings, StepControl
from gelatina.sweeps import Range, SweepResult, sweep

__all__ = [
    "CollisionParameters",
    "ContactResponse",
    "DamagedRecordingError",
    "GelatinaError",
    "Material",
    "Model",
    "Range",
    "Recording",
    "RecordingError",
    "RunSettings",
    "Scene",
    "SceneError",
    "StepControl",
    "SweepResult",
    "__version__",
    "collision",
    "load",
    "mesh",
    "select",
    "specs",
    "sweep",
]
