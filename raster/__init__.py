"""raster: classic hidden-surface and illumination methods in NumPy.

>>> import raster
>>> scene = raster.load_scene("scenes/cornell.toml")
>>> img = raster.render(scene, hsr="zbuffer", shading="phong")
>>> raster.write_exr("out.exr", img)
>>> raster.write_mitsuba_xml("scene.xml", scene)     # the scene for Mitsuba 3's own plugins

The stages, one folder or module each: the scene (``camera``, ``mesh``, ``scene``,
``loader``, ``lights/``), object space (``geometry``), visibility (``hsr/``, handing on
``fragments``), surface points (``surface``), shadows (``shadows/``), shading
(``shading/``: the illumination model and the flat, Gouraud and Phong modes), composite
(``composite``), the image (``image``) and its files (``output/``: EXR, PNG, and the scene
for Mitsuba 3, ``output/mitsuba.py``).
"""

from . import memory, mesh
from .camera import Camera
from .errors import SceneError
from .geometry import prepare
from .image import Image
from .lights import AreaLight, DirectionalLight, Light, PointLight, SpotLight
from .loader import load_scene
from .mesh import Mesh
from .output.exr import read_exr, write_exr
from .output.mitsuba import MitsubaGapWarning, mitsuba_gaps, to_mitsuba, write_mitsuba_xml
from .output.preview import write_png
from .plan import Plan, plan
from .render import METHODS, TransparencyWarning, render
from .scene import Material, Object, Scene

__all__ = [
    "AreaLight", "Camera", "DirectionalLight", "Image", "Light", "METHODS", "Material", "Mesh", "MitsubaGapWarning",
    "Object", "Plan", "PointLight", "Scene", "SceneError", "SpotLight", "TransparencyWarning", "load_scene", "mesh",
    "mitsuba_gaps", "plan", "prepare", "read_exr", "render", "to_mitsuba", "write_exr", "write_mitsuba_xml",
    "write_png",
]
