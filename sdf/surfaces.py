"""Textured surface plates: procedural height field -> watertight trimesh slab -> SDFormat.

A plate is a slab whose top is the relief of a :class:`SurfaceSpec` (see :mod:`sdf.heightfields`)
over the stroke area ``size = (Lx, Ly)``, with flat sides and a flat bottom. Its frame (body
``plate``, and frame ``top`` equal to it) is at the centre of the top, z up: the highest point of
the relief is at z = 0 and the bottom at z = -thickness. :func:`write_surface_sdf` writes into
:func:`sdf.cache_dir`

- ``<stem>_collision.obj``: the full-resolution slab, a *rigid hydroelastic* mesh (a rigid
  ``.obj`` keeps its texture in Drake, a compliant one would be replaced by its convex hull);
- ``<stem>_visual.obj``: the same slab on a coarser grid (decimated), with vertex normals, and
  optionally a baked diffuse texture (``.mtl`` + ``.png`` with ``map_Kd``) whose colour and
  brightness pattern are independent of the relief (so vision cannot read the tactile texture);
- ``<stem>.sdf``: the model, referencing both meshes by relative paths.

``<stem>`` is ``surface_<hash>`` of everything that defines the files, so a plate is generated
once and then reused. Keep plates small: registering a rigid hydroelastic mesh costs ~0.7 s per
67k triangles (docs/drake_notes.md); the default 6 x 1.5 cm at 0.25 mm is ~29k triangles.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from models.validation import check_array, check_positive
from sdf import cache_dir, heightfields
from sdf._slab_mesh import slab_mesh

__all__ = [
    "FORMAT_VERSION",
    "MATERIALS",
    "MAX_PLATE_TRIANGLES",
    "SurfaceSpec",
    "height_field",
    "make_surface_mesh",
    "slab_mesh",
    "surface_grid",
    "write_surface_sdf",
]

#: Texture kind -> (height-field function, whether it takes an rng).
_KINDS = {
    "flat": (heightfields.flat, False),
    "ridges": (heightfields.ridges, False),
    "crosshatch": (heightfields.crosshatch, False),
    "bumps": (heightfields.bumps, True),
    "grains": (heightfields.grains, True),
    "mosaic": (heightfields.mosaic, True),
    "layered": (heightfields.layered, True),
}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: Version of the generated files (bump when they change for the same arguments). 2: the slab's
#: bottom as strips (:func:`slab_mesh`) instead of a fan; simulations on it differ in rounding,
#: which contact can amplify, so data simulated on plates key on it (``diagrams.tactile``).
FORMAT_VERSION = 2


@dataclass(frozen=True)
class SurfaceSpec:
    """A texture: its kind, the parameters of its height-field function, and a seed.

    Attributes
    ----------
    kind : str
        One of ``"flat"``, ``"ridges"``, ``"crosshatch"``, ``"bumps"``, ``"grains"``,
        ``"mosaic"``, ``"layered"``; the function of that name in :mod:`sdf.heightfields`.
    params : dict
        Keyword arguments of that function (SI units: metres, radians); unset ones take the
        function's defaults.
    seed : int
        Seed of the random textures (ignored by deterministic ones).
    """

    kind: str
    params: dict = field(default_factory=dict)
    seed: int = 0

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"kind must be one of {sorted(_KINDS)}, got {self.kind!r}")
        if not isinstance(self.params, dict):
            raise ValueError(f"params must be a dict, got {type(self.params).__name__}")
        func = _KINDS[self.kind][0]
        allowed = set(func.__code__.co_varnames[: func.__code__.co_argcount]) - {"x", "y", "rng"}
        unknown = set(self.params) - allowed
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {sorted(unknown)} for kind {self.kind!r}; "
                f"expected some of {sorted(allowed)}"
            )
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {self.seed!r}")

    def key(self) -> str:
        """A stable 12-hex-digit hash of the spec."""
        text = json.dumps(
            {"kind": self.kind, "params": self.params, "seed": int(self.seed)},
            sort_keys=True,
            default=float,
        )
        return hashlib.sha1(text.encode()).hexdigest()[:12]


#: Named materials for the tactile experiments (a mix of similar and distinct textures).
MATERIALS: dict[str, SurfaceSpec] = {
    "smooth": SurfaceSpec("flat"),
    "ridges_2mm": SurfaceSpec("ridges", {"period": 2e-3, "depth": 3e-4}),
    "ridges_3mm": SurfaceSpec("ridges", {"period": 3e-3, "depth": 3e-4}),
    "ridges_2mm_square": SurfaceSpec("ridges", {"period": 2e-3, "depth": 3e-4,
                                                "profile": "square"}),
    "knurl": SurfaceSpec("crosshatch", {"period": 2.5e-3, "depth": 3e-4}),
    "studs": SurfaceSpec("bumps", {"spacing": 3e-3, "radius": 1e-3, "height": 4e-4}, seed=1),
    "sandpaper_fine": SurfaceSpec("grains", {"rms": 3e-5, "correlation_length": 2.5e-4}, seed=2),
    "sandpaper_coarse": SurfaceSpec("grains", {"rms": 8e-5, "correlation_length": 6e-4}, seed=3),
    "mosaic": SurfaceSpec("mosaic", {"tile_size": 1e-2}, seed=4),
    "mosaic_small_tiles": SurfaceSpec("mosaic", {"tile_size": 5e-3, "cement_width": 1e-3},
                                      seed=5),
    "ridges_on_grain": SurfaceSpec("layered", {"layers": [
        {"kind": "ridges", "period": 4e-3, "depth": 3e-4},
        {"kind": "grains", "rms": 3e-5, "correlation_length": 4e-4}]}, seed=6),
}


def _grid_shape(size, resolution: float) -> tuple[int, int, float]:
    """Numbers of grid points (nx, ny) and spacing of a plate's top grid."""
    size = check_array(size, "size", shape=(2,))
    check_positive(size, "size")
    resolution = float(check_positive(resolution, "resolution"))
    nx = max(int(round(size[0] / resolution)), 1) + 1
    dx = size[0] / (nx - 1)
    ny = max(int(round(size[1] / dx)), 1) + 1
    return nx, ny, dx


def surface_grid(size=(0.06, 0.015), resolution: float = 2.5e-4):
    """Grid of the plate's top, centred on the origin.

    Parameters
    ----------
    size : array_like, shape (2,)
        Plate extent (Lx, Ly), m.
    resolution : float
        Target grid spacing, m (the actual spacing divides Lx and Ly as closely as possible,
        equal along x and y).

    Returns
    -------
    x, y : numpy.ndarray, shape (ny, nx)
        ``meshgrid`` coordinates, m.
    """
    nx, ny, dx = _grid_shape(size, resolution)
    xs = (np.arange(nx) - (nx - 1) / 2) * dx
    ys = (np.arange(ny) - (ny - 1) / 2) * dx
    return np.meshgrid(xs, ys)


def height_field(spec: SurfaceSpec, x, y) -> np.ndarray:
    """Evaluate a spec's relief on a grid, shifted so its maximum is 0.

    Parameters
    ----------
    spec : SurfaceSpec
        The texture.
    x, y : array_like, shape (ny, nx)
        A uniform ``meshgrid``, m.

    Returns
    -------
    numpy.ndarray, shape (ny, nx)
        Heights <= 0, m.
    """
    if not isinstance(spec, SurfaceSpec):
        raise ValueError(f"spec must be a SurfaceSpec, got {type(spec).__name__}")
    func, random = _KINDS[spec.kind]
    if random:
        h = func(x, y, np.random.default_rng(spec.seed), **spec.params)
    else:
        h = func(x, y, **spec.params)
    return h - h.max()


#: Default cap on a plate's triangles: rigid hydroelastic registration takes ~0.7 s per 67k
#: triangles, so ~2 s at the cap (a 12 x 4.5 cm plate at 0.25 mm has 177k).
MAX_PLATE_TRIANGLES = 200_000


def _top_grid(spec: SurfaceSpec, size, resolution: float, max_triangles: int):
    """Grid and relief of a plate's top, refusing meshes over ``max_triangles``."""
    nx, ny, dx = _grid_shape(size, resolution)
    n_triangles = 2 * (nx - 1) * (ny - 1) + 6 * (nx + ny - 2)
    if n_triangles > max_triangles:
        raise ValueError(
            f"a {(nx - 1) * dx:g} x {(ny - 1) * dx:g} m plate at "
            f"resolution {resolution:g} m has {n_triangles} triangles > max_triangles = "
            f"{max_triangles}: crop size to the stroke area or coarsen the resolution"
        )
    x, y = surface_grid(size, resolution)
    return x, y, height_field(spec, x, y)


def make_surface_mesh(
    spec: SurfaceSpec,
    size=(0.06, 0.015),
    resolution: float = 2.5e-4,
    thickness: float = 5e-3,
    max_triangles: int = MAX_PLATE_TRIANGLES,
) -> trimesh.Trimesh:
    """The plate of a texture as a closed watertight slab.

    Parameters
    ----------
    spec : SurfaceSpec
        The texture.
    size : array_like, shape (2,)
        The stroke area (Lx, Ly) the plate is cropped to, m.
    resolution : float
        Grid spacing, m (resolve the finest feature with >= 4-8 points).
    thickness : float
        Slab thickness below the highest point, m.
    max_triangles : int
        Refuse larger meshes (registration cost grows with size, docs/drake_notes.md; the
        default :data:`MAX_PLATE_TRIANGLES` registers in about 2 s).

    Returns
    -------
    trimesh.Trimesh
        Top relief at z = h <= 0, bottom at z = -thickness, centred in x and y.

    Raises
    ------
    ValueError
        On bad arguments or a mesh over ``max_triangles`` (the message gives the count).
    """
    x, y, h = _top_grid(spec, size, resolution, max_triangles)
    return slab_mesh(x, y, h, thickness)


def _texture_image(color, albedo_variation: float, seed: int, pixels: int = 256) -> np.ndarray:
    """An RGB uint8 image: ``color`` times a smooth brightness pattern of its own seed."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(0, 1, pixels)
    gx, gy = np.meshgrid(xs, xs)
    pattern = heightfields.grains(gx, gy, rng, rms=1.0, correlation_length=0.03)
    brightness = np.clip(1 + albedo_variation * pattern, 0, 1.5)
    rgb = np.clip(np.asarray(color)[None, None, :3] * brightness[..., None], 0, 1)
    return (rgb * 255).round().astype(np.uint8)


def _atomic_write(path: Path, data: bytes | str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    if isinstance(data, str):
        tmp.write_text(data)
    else:
        tmp.write_bytes(data)
    tmp.replace(path)


def write_surface_sdf(
    spec: SurfaceSpec,
    size=(0.06, 0.015),
    resolution: float = 2.5e-4,
    thickness: float = 5e-3,
    mu: float = 0.5,
    visual_max_triangles: int = 20_000,
    color=(0.6, 0.6, 0.6),
    texture: bool = False,
    albedo_variation: float = 0.25,
    texture_seed: int = 0,
    directory: str | Path | None = None,
    max_triangles: int = MAX_PLATE_TRIANGLES,
    name: str | None = None,
) -> Path:
    """Generate (or reuse) a plate's meshes and SDF in the cache; return the SDF path.

    Parameters
    ----------
    spec : SurfaceSpec
        The texture.
    size, resolution, thickness, max_triangles
        As in :func:`make_surface_mesh`.
    mu : float
        Coulomb friction of the plate (static = dynamic).
    visual_max_triangles : int
        The visual mesh is the same relief subsampled on a grid coarse enough to stay below this.
    color : sequence of 3 float
        Diffuse RGB in [0, 1].
    texture : bool
        Bake a diffuse texture (``map_Kd``): ``color`` times a smooth brightness pattern drawn
        from ``texture_seed`` (independent of the relief), of relative amplitude
        ``albedo_variation``.
    directory : str or Path, optional
        Output directory; default :func:`sdf.cache_dir`.
    name : str, optional
        Model name (an identifier); default ``surface_<hash>``.

    Returns
    -------
    pathlib.Path
        The ``.sdf`` file: body ``plate`` and frame ``top`` at the centre of the top
        (the highest point of the relief at z = 0).
    """
    if not isinstance(spec, SurfaceSpec):
        raise ValueError(f"spec must be a SurfaceSpec, got {type(spec).__name__}")
    size = check_array(size, "size", shape=(2,))
    mu = float(check_positive(mu, "mu"))
    color = check_array(color, "color", shape=(3,))
    if np.any((color < 0) | (color > 1)):
        raise ValueError(f"color must be RGB in [0, 1], got {color.tolist()}")
    visual_max_triangles = int(check_positive(visual_max_triangles, "visual_max_triangles"))
    config = {
        "version": FORMAT_VERSION,
        "spec": spec.key(),
        "size": size.tolist(),
        "resolution": float(resolution),
        "thickness": float(thickness),
        "mu": mu,
        "visual_max_triangles": visual_max_triangles,
        "color": color.tolist(),
        "texture": [bool(texture), float(albedo_variation), int(texture_seed)] if texture else 0,
        "name": name,
    }
    if name is not None and not (isinstance(name, str) and _NAME.match(name)):
        raise ValueError(f"name must be an identifier (letters, digits, _), got {name!r}")
    stem = "surface_" + hashlib.sha1(json.dumps(config, sort_keys=True).encode()).hexdigest()[:12]
    out_dir = Path(directory) if directory is not None else cache_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    sdf_path = out_dir / f"{stem}.sdf"
    if sdf_path.exists():  # written last: its presence means the meshes are complete
        return sdf_path

    x, y, h = _top_grid(spec, size, resolution, max_triangles)
    ny, nx = x.shape
    collision = slab_mesh(x, y, h, thickness)
    _atomic_write(out_dir / f"{stem}_collision.obj", collision.export(file_type="obj"))

    # decimated visual: the same relief on every step-th grid node (and the last row/column)
    step = max(1, int(np.ceil(np.sqrt(2 * (nx - 1) * (ny - 1) / visual_max_triangles))))
    while True:
        cols = np.unique(np.r_[np.arange(0, nx, step), nx - 1])
        rows = np.unique(np.r_[np.arange(0, ny, step), ny - 1])
        if 2 * (len(cols) - 1) * (len(rows) - 1) <= visual_max_triangles or len(rows) <= 2:
            break
        step += 1
    vx, vy = np.meshgrid(x[0, cols], y[rows, 0])
    visual = slab_mesh(vx, vy, h[np.ix_(rows, cols)], thickness)
    material_xml = (
        f"<material><diffuse>{color[0]:.3g} {color[1]:.3g} {color[2]:.3g} 1</diffuse></material>"
    )
    visual_name = f"{stem}_visual.obj"
    if texture:
        from PIL import Image

        uv = (visual.vertices[:, :2] - [x.min(), y.min()]) / [size[0], size[1]]
        image = Image.fromarray(_texture_image(color, albedo_variation, texture_seed))
        visual.visual = trimesh.visual.TextureVisuals(uv=np.clip(uv, 0, 1), image=image)
        text, files = trimesh.exchange.obj.export_obj(
            visual, include_normals=True, include_texture=True, return_texture=True,
            mtl_name=f"{stem}_visual.mtl",
        )
        (png,) = [data for name, data in files.items() if name.endswith(".png")]
        _atomic_write(out_dir / f"{stem}_diffuse.png", png)
        _atomic_write(
            out_dir / f"{stem}_visual.mtl",
            "newmtl material_0\nKa 1 1 1\nKd 1 1 1\nKs 0.1 0.1 0.1\nNs 10\n"
            f"map_Kd {stem}_diffuse.png\n",
        )
        material_xml = ""  # the .mtl's map_Kd gives the colour
    else:
        text = trimesh.exchange.obj.export_obj(visual, include_normals=True)
    _atomic_write(out_dir / visual_name, text)

    # nominal inertia of a 2000 kg/m^3 slab (the lead welds plates to the world)
    mass = 2000.0 * size[0] * size[1] * thickness
    ixx = mass * (size[1] ** 2 + thickness**2) / 12
    iyy = mass * (size[0] ** 2 + thickness**2) / 12
    izz = mass * (size[0] ** 2 + size[1] ** 2) / 12
    sdf_text = f"""<?xml version="1.0"?>
<!-- Generated by sdf/surfaces.py: {spec.kind} {json.dumps(spec.params, default=float)},
     seed {spec.seed}; {size[0]:g} x {size[1]:g} m at {resolution:g} m, {len(collision.faces)}
     collision triangles, {len(visual.faces)} visual triangles. Body `plate`: origin at the centre
     of the top, highest point at z = 0, bottom at z = -{thickness:g}. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{name or stem}">
    <link name="plate">
      <pose>0 0 0 0 0 0</pose>
      <inertial>
        <pose>0 0 {-thickness / 2:.6g} 0 0 0</pose>
        <mass>{mass:.6g}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="plate_visual">
        <geometry><mesh><uri>{visual_name}</uri></mesh></geometry>
        {material_xml}
      </visual>
      <collision name="plate_collision">
        <geometry><mesh><uri>{stem}_collision.obj</uri></mesh></geometry>
        <drake:proximity_properties>
          <drake:rigid_hydroelastic/>
          <drake:mu_dynamic>{mu:.6g}</drake:mu_dynamic>
          <drake:mu_static>{mu:.6g}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
    <frame name="top" attached_to="plate">
      <pose relative_to="plate">0 0 0 0 0 0</pose>
    </frame>
  </model>
</sdf>
"""
    _atomic_write(sdf_path, sdf_text)
    return sdf_path
