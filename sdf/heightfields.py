"""Procedural height fields h(x, y) for textured surface plates (pure numpy / scipy).

Every function takes the grid coordinates ``x`` (shape (ny, nx)) and ``y`` (same shape), as from
``numpy.meshgrid(xs, ys)`` with uniform spacing, in metres, and returns the relief ``h`` (same
shape, metres). Random textures take a ``numpy.random.Generator``. Offsets are arbitrary: the mesh
builder shifts the field so that its highest point is at z = 0.

Textures (the seed's surfaces have "rich multi-scale textures", e.g. a mosaic: the coarse layout of
the tiles plus the fine texture of tiles and cement, section 6.4.1):

- :func:`ridges`: parallel ridges of a period, depth, direction and profile (sine, triangle,
  square with softened edges): the stroke of a pin at speed v across them excites v / period.
- :func:`crosshatch`: two ridge sets at +-angle (a knurl).
- :func:`bumps`: spherical-cap bumps on a jittered square lattice (a studded / dotted surface).
- :func:`grains`: Gaussian-filtered white noise of a given rms and correlation length (sand paper,
  paper, stone, fabric-like roughness).
- :func:`mosaic`: tiles (running bond or grid) with random heights and tilts, a fine grain on each
  tile, and recessed cement joints with their own grain.
- :func:`layered`: the sum of several of the above (e.g. coarse ridges with a fine grain on top).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from models.validation import check_array, check_positive

__all__ = ["bumps", "crosshatch", "flat", "grains", "layered", "mosaic", "ridges"]

_PROFILES = ("sine", "triangle", "square")


def _grid(x, y) -> tuple[np.ndarray, np.ndarray, float]:
    """Check a uniform meshgrid; return x, y and the grid spacing."""
    x = check_array(x, "x", ndim=2)
    y = check_array(y, "y", ndim=2)
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same shape, got {x.shape} and {y.shape}")
    if x.shape[0] < 2 or x.shape[1] < 2:
        raise ValueError(f"x and y must be grids of at least 2 x 2 points, got {x.shape}")
    dx = float(x[0, 1] - x[0, 0])
    dy = float(y[1, 0] - y[0, 0])
    if dx <= 0 or dy <= 0 or not np.isclose(dx, dy, rtol=1e-6):
        raise ValueError(
            "x and y must be a meshgrid(xs, ys) with equal increasing spacing, "
            f"got dx = {dx:g}, dy = {dy:g}"
        )
    return x, y, dx


def flat(x, y) -> np.ndarray:
    """A flat surface: h = 0."""
    x, _, _ = _grid(x, y)
    return np.zeros_like(x)


def ridges(
    x,
    y,
    period: float = 2e-3,
    depth: float = 3e-4,
    angle: float = 0.0,
    profile: str = "sine",
    phase: float = 0.0,
) -> np.ndarray:
    """Parallel ridges.

    Parameters
    ----------
    x, y : array_like, shape (ny, nx)
        Grid coordinates, m.
    period : float
        Ridge spacing, m.
    depth : float
        Peak-to-valley depth, m.
    angle : float
        Direction of the ridge *wave vector* from +x, rad (0: ridges run along y, so a stroke
        along x crosses them).
    profile : {"sine", "triangle", "square"}
        Cross-section; "square" has edges softened over period / 20.
    phase : float
        Phase offset, rad.

    Returns
    -------
    numpy.ndarray, shape (ny, nx)
        Heights in [-depth, 0], m.
    """
    x, y, _ = _grid(x, y)
    period = float(check_positive(period, "period"))
    depth = float(check_positive(depth, "depth"))
    if profile not in _PROFILES:
        raise ValueError(f"profile must be one of {_PROFILES}, got {profile!r}")
    u = 2 * np.pi * (x * np.cos(angle) + y * np.sin(angle)) / period + phase
    if profile == "sine":
        wave = np.cos(u)
    elif profile == "triangle":
        wave = 1 - 2 * np.abs(((u / np.pi) % 2) - 1)  # +1 at crests, -1 in valleys
        wave = -wave
    else:
        wave = np.tanh(10 * np.cos(u)) / np.tanh(10)
    return depth / 2 * (wave - 1)


def crosshatch(
    x, y, period: float = 2e-3, depth: float = 3e-4, angle: float = np.pi / 4
) -> np.ndarray:
    """Two ridge sets at +-``angle`` (a knurl); heights in [-depth, 0], m."""
    a = ridges(x, y, period=period, depth=depth / 2, angle=angle)
    b = ridges(x, y, period=period, depth=depth / 2, angle=-angle)
    return a + b


def bumps(
    x,
    y,
    rng: np.random.Generator,
    spacing: float = 3e-3,
    radius: float = 1e-3,
    height: float = 4e-4,
    jitter: float = 0.2,
) -> np.ndarray:
    """Spherical-cap bumps on a jittered square lattice.

    Parameters
    ----------
    x, y : array_like, shape (ny, nx)
        Grid coordinates, m.
    rng : numpy.random.Generator
        Draws the per-site jitter.
    spacing : float
        Lattice spacing, m.
    radius : float
        Base radius of a bump, m (at most ``spacing / 2`` so bumps do not merge).
    height : float
        Bump height, m (at most ``radius``).
    jitter : float
        Site displacement as a fraction of ``spacing`` (uniform in +-jitter / 2 per axis).

    Returns
    -------
    numpy.ndarray, shape (ny, nx)
        Heights in [0, height], m.
    """
    x, y, _ = _grid(x, y)
    spacing = float(check_positive(spacing, "spacing"))
    radius = float(check_positive(radius, "radius"))
    height = float(check_positive(height, "height"))
    jitter = float(check_positive(jitter, "jitter", allow_zero=True))
    if height > radius:
        raise ValueError(f"height ({height:g}) must be at most radius ({radius:g})")
    if radius > spacing / 2:
        raise ValueError(f"radius ({radius:g}) must be at most spacing / 2 ({spacing / 2:g})")
    R = (radius**2 + height**2) / (2 * height)  # sphere radius of the cap
    i0 = int(np.floor(x.min() / spacing)) - 1
    j0 = int(np.floor(y.min() / spacing)) - 1
    ni = int(np.ceil(x.max() / spacing)) - i0 + 2
    nj = int(np.ceil(y.max() / spacing)) - j0 + 2
    offsets = rng.uniform(-jitter / 2, jitter / 2, size=(2, nj, ni)) * spacing
    ci = np.rint(x / spacing).astype(int)
    cj = np.rint(y / spacing).astype(int)
    h = np.zeros_like(x)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            i = ci + di
            j = cj + dj
            sx = i * spacing + offsets[0, j - j0, i - i0]
            sy = j * spacing + offsets[1, j - j0, i - i0]
            r2 = (x - sx) ** 2 + (y - sy) ** 2
            cap = np.sqrt(np.maximum(R**2 - r2, 0.0)) - (R - height)
            h = np.maximum(h, cap)
    return h


def grains(
    x,
    y,
    rng: np.random.Generator,
    rms: float = 5e-5,
    correlation_length: float = 3e-4,
) -> np.ndarray:
    """Isotropic random roughness: white noise smoothed by a Gaussian, scaled to ``rms``.

    Parameters
    ----------
    x, y : array_like, shape (ny, nx)
        Grid coordinates, m.
    rng : numpy.random.Generator
        Draws the noise (one value per grid point: the field depends on the grid).
    rms : float
        Root-mean-square height, m.
    correlation_length : float
        Standard deviation of the smoothing Gaussian, m (at least the grid spacing).

    Returns
    -------
    numpy.ndarray, shape (ny, nx)
        Zero-mean heights, m.
    """
    x, y, dx = _grid(x, y)
    rms = float(check_positive(rms, "rms"))
    correlation_length = float(check_positive(correlation_length, "correlation_length"))
    noise = rng.standard_normal(x.shape)
    field = gaussian_filter(noise, sigma=max(correlation_length / dx, 1.0), mode="wrap")
    field -= field.mean()
    return field * (rms / max(float(field.std()), 1e-300))


def mosaic(
    x,
    y,
    rng: np.random.Generator,
    tile_size: float = 1.0e-2,
    cement_width: float = 1.5e-3,
    cement_depth: float = 6e-4,
    tile_height_jitter: float = 1e-4,
    tile_tilt: float = 0.005,
    tile_rms: float = 2e-5,
    cement_rms: float = 6e-5,
    grain_length: float = 3e-4,
    running_bond: bool = True,
) -> np.ndarray:
    """A mosaic: a coarse tile layout with fine tile and cement textures.

    Parameters
    ----------
    x, y : array_like, shape (ny, nx)
        Grid coordinates, m.
    rng : numpy.random.Generator
        Draws tile heights and tilts and the two grains.
    tile_size : float
        Tile pitch (tile + joint), m.
    cement_width : float
        Width of the joints between tiles, m.
    cement_depth : float
        Depth of the joints below the tile faces, m.
    tile_height_jitter : float
        Standard deviation of each tile's height offset, m.
    tile_tilt : float
        Standard deviation of each tile's slope (rad, small), per axis.
    tile_rms, cement_rms : float
        Rms of the fine grain on the tiles and in the cement, m.
    grain_length : float
        Correlation length of both grains, m.
    running_bond : bool
        Offset every other row by half a tile (brick bond); else a square grid.

    Returns
    -------
    numpy.ndarray, shape (ny, nx)
        Heights, m (tiles near 0, joints near -cement_depth).
    """
    x, y, _ = _grid(x, y)
    tile_size = float(check_positive(tile_size, "tile_size"))
    cement_width = float(check_positive(cement_width, "cement_width"))
    if cement_width >= tile_size:
        raise ValueError(f"cement_width ({cement_width:g}) must be below tile_size ({tile_size:g})")
    cement_depth = float(check_positive(cement_depth, "cement_depth"))
    # tile (row 0, column 0) is centred on the origin, so a stroke along y = 0 crosses tiles
    row = np.floor(y / tile_size + 0.5).astype(int)
    shift = (row % 2) * 0.5 * tile_size if running_bond else 0.0
    col = np.floor((x + shift) / tile_size + 0.5).astype(int)
    r0, c0 = row.min(), col.min()
    nr, nc = row.max() - r0 + 1, col.max() - c0 + 1
    offset = rng.normal(0.0, tile_height_jitter, size=(nr, nc)) if tile_height_jitter > 0 else (
        np.zeros((nr, nc))
    )
    tilt = rng.normal(0.0, tile_tilt, size=(2, nr, nc)) if tile_tilt > 0 else np.zeros((2, nr, nc))
    # local coordinates in the tile, centred
    u = (x + shift) - col * tile_size
    v = y - row * tile_size
    ri, ci = row - r0, col - c0
    tile_face = offset[ri, ci] + tilt[0, ri, ci] * u + tilt[1, ri, ci] * v
    tile_face = tile_face + grains(x, y, rng, rms=tile_rms, correlation_length=grain_length)
    cement = -cement_depth + grains(x, y, rng, rms=cement_rms, correlation_length=grain_length)
    # distance to the tile's edge; a smooth shoulder (quarter width) between face and joint
    edge = tile_size / 2 - np.maximum(np.abs(u), np.abs(v))
    half_joint = cement_width / 2
    shoulder = max(cement_width / 4, 1e-12)
    w = np.clip((edge - half_joint) / shoulder, 0.0, 1.0)
    w = w * w * (3 - 2 * w)  # smoothstep: 0 in the joint, 1 on the tile
    return w * tile_face + (1 - w) * cement


#: Layer kinds of :func:`layered`: name -> (function, whether it takes an rng).
_LAYER_KINDS = {
    "flat": (flat, False),
    "ridges": (ridges, False),
    "crosshatch": (crosshatch, False),
    "bumps": (bumps, True),
    "grains": (grains, True),
    "mosaic": (mosaic, True),
}


def layered(x, y, rng: np.random.Generator, layers=()) -> np.ndarray:
    """The sum of several textures (multi-scale reliefs).

    Parameters
    ----------
    x, y : array_like, shape (ny, nx)
        Grid coordinates, m.
    rng : numpy.random.Generator
        Each random layer draws from its own child generator (``rng.spawn``), in order.
    layers : sequence of dict
        One dict per layer: ``"kind"`` (``"ridges"``, ``"crosshatch"``, ``"bumps"``, ``"grains"``,
        ``"mosaic"`` or ``"flat"``) and that function's keyword arguments (SI units), e.g.
        ``[{"kind": "ridges", "period": 4e-3}, {"kind": "grains", "rms": 2e-5}]``.

    Returns
    -------
    numpy.ndarray, shape (ny, nx)
        The summed heights, m.
    """
    x, y, _ = _grid(x, y)
    if not isinstance(layers, (list, tuple)) or not layers:
        raise ValueError(f"layers must be a non-empty list of dicts, got {layers!r}")
    h = np.zeros_like(x)
    children = rng.spawn(len(layers))
    for i, layer in enumerate(layers):
        if not isinstance(layer, dict) or layer.get("kind") not in _LAYER_KINDS:
            raise ValueError(
                f"layers[{i}] must be a dict with 'kind' in {sorted(_LAYER_KINDS)}, got {layer!r}"
            )
        func, random = _LAYER_KINDS[layer["kind"]]
        params = {k: v for k, v in layer.items() if k != "kind"}
        h = h + (func(x, y, children[i], **params) if random else func(x, y, **params))
    return h
