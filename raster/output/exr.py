"""Linear OpenEXR output (and input, for round trips and tests).

Channels, all float32 (so that every reader sees the numbers as they are):

* ``R``, ``G``, ``B``: linear radiance;
* ``Z``: the distance from the eye along the pixel ray to the visible surface (not the
  planar depth most tools assume), inf where nothing is seen;
* ``N.X``, ``N.Y``, ``N.Z``: the unit shading normal in world space (0 where nothing is seen);
* ``object_id``: the index of the object seen (names in the header), -1 for none;
  ``face``: the face index in that object's mesh, -1 for none (integers held exactly);
* ``shadow.<light>``: per light, the blocked share of the light at the visible point;
* ``<light>.R``, ``<light>.G``, ``<light>.B``: each light's contribution, when the image
  has it (``render(per_light=True)``).

Every value is finite but ``Z`` where nothing is seen (:mod:`raster.output.finite`).

Header attributes: the standard ``worldToCamera`` and ``worldToNDC`` matrices (OpenEXR's
conventions: camera x right, y up, z forward; NDC (0, 0) top-left, (1, 1) bottom-right;
row vectors, ``p' = p M``), ``software`` (program and version), ``comments`` (a summary),
and ``raster:`` attributes: the camera (``eye``, ``target``, ``up``, ``fov`` along x in
degrees, ``near``), the object and light names in index order, what ``Z`` means, and the
methods used. Files are written to a temporary file in the same folder and renamed into
place, so a reader never sees half a file.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from ..errors import SceneError
from ..files import check_target, write_atomically
from .finite import require_finite

DEPTH_MEANING = "distance from the eye along the pixel ray (not planar depth); inf where nothing is seen"


def program() -> str:
    """'raster <version>'."""
    try:
        return f"raster {version('raster')}"
    except PackageNotFoundError:
        return "raster (not installed)"


def channels_of(image) -> dict[str, np.ndarray]:
    """The EXR channels of ``image`` (see the module docstring), checked to be finite."""
    rgb = np.asarray(image.rgb, dtype=np.float32)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise SceneError(f"write_exr: expected rgb of shape (H, W, 3), got {rgb.shape}")
    lights = _light_names(image)
    layers = {"R": rgb[..., 0], "G": rgb[..., 1], "B": rgb[..., 2], "Z": image.depth,
              "N.X": image.normal[..., 0], "N.Y": image.normal[..., 1], "N.Z": image.normal[..., 2],
              "object_id": image.object_id, "face": image.face}
    for i, name in enumerate(lights):
        layers[f"shadow.{name}"] = image.shadow[..., i]
        if image.per_light is not None:
            for k, c in enumerate("RGB"):
                layers[f"{name}.{c}"] = image.per_light[..., i, k]
    out = {name: np.ascontiguousarray(values, dtype=np.float32) for name, values in layers.items()}
    require_finite(image, out, "write_exr")
    return out


def header_of(image) -> dict:
    """The EXR header attributes of ``image`` (see the module docstring)."""
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, "software": program()}
    scene, stats = getattr(image, "scene", None), getattr(image, "stats", {}) or {}
    if scene is None:
        return header
    cam = scene.camera
    world_to_camera = np.eye(4)
    world_to_camera[:3, :3] = (cam.rotation * [[1], [-1], [1]]).T         # rows right, up, forward as columns
    world_to_camera[3, :3] = -cam.eye @ world_to_camera[:3, :3]
    w, h = cam.size
    # camera (x right, y up, z forward) -> homogeneous NDC (x right, y down, 0 at the top left)
    to_ndc = np.array([[cam.focal / w, 0, 0, 0], [0, -cam.focal / h, 0, 0], [0.5, 0.5, 0, 1], [0, 0, 1, 0]])
    header.update({
        "worldToCamera": world_to_camera.astype(np.float32),
        "worldToNDC": (world_to_camera @ to_ndc).astype(np.float32),
        "comments": f"{w}x{h}, hsr={stats.get('hsr')}, shading={stats.get('shading')}, "
                    f"shadows={stats.get('shadows')}; object_id indexes raster:objects",
        "raster:eye": cam.eye.astype(np.float32), "raster:target": cam.target.astype(np.float32),
        "raster:up": cam.up.astype(np.float32), "raster:fov": float(cam.fov), "raster:fovAxis": "x",
        "raster:near": float(cam.near), "raster:Z": DEPTH_MEANING,
        "raster:objects": [o.name for o in scene.objects] or [""],
        "raster:lights": list(scene.light_names) or [""],
        "raster:hsr": str(stats.get("hsr")), "raster:shading": str(stats.get("shading")),
        "raster:shadows": str(stats.get("shadows")),
    })
    return header


def write_exr(path, image) -> Path:
    """Write ``image`` (a :class:`raster.Image`) to ``path`` (ending in .exr) atomically;
    returns the path. SceneError when the path cannot be written or a channel is not finite."""
    return write_atomically(*exr_job(path, image))


def exr_job(path, image) -> tuple:
    """``(path, write, suffix)`` for :func:`raster.files.write_all_atomically`: the path
    checked, the channels made and checked, nothing written yet."""
    return layers_job(path, header_of(image), channels_of(image))


def layers_job(path, header: dict, channels: dict) -> tuple:
    """``(path, write, suffix)`` writing float32 ``channels`` under ``header`` to ``path``
    (ending in .exr), for :func:`raster.files.write_all_atomically`."""
    import OpenEXR

    path = check_target(path, ".exr")

    def write(tmp):
        with OpenEXR.File(header, channels) as f:
            f.write(tmp)

    return path, write, ".exr"


def read_exr(path) -> dict:
    """The contents of an EXR file written by :func:`write_exr`: ``rgb`` (H, W, 3), ``depth``,
    ``object_id`` and ``face`` (int32), ``normal`` (H, W, 3), ``shadow`` (H, W, lights), and
    ``channels`` (every channel by name) and ``header`` (every attribute)."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = {name: c.pixels for name, c in f.channels().items()}
        header = dict(f.header())
    out = {"rgb": np.stack([ch["R"], ch["G"], ch["B"]], axis=-1), "channels": ch, "header": header}
    if "Z" in ch:
        out["depth"] = ch["Z"]
    for name in ("object_id", "face"):
        if name in ch:
            out[name] = ch[name].astype(np.int32)
    if "N.X" in ch:
        out["normal"] = np.stack([ch["N.X"], ch["N.Y"], ch["N.Z"]], axis=-1)
    lights = [n for n in header.get("raster:lights", []) if n]
    if lights and all(f"shadow.{n}" in ch for n in lights):
        out["shadow"] = np.stack([ch[f"shadow.{n}"] for n in lights], axis=-1)
    return out


def _light_names(image):
    scene = getattr(image, "scene", None)
    if scene is not None:
        return list(scene.light_names)
    return [f"light{i}" for i in range(image.shadow.shape[-1])]
