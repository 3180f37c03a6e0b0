"""The plan of the simulated materials data set of [1]_: materials, surfaces, configuration.

:class:`DatasetConfig` defines a data set.

Materials (:data:`DATASET_MATERIALS`, 17): procedurally generated reliefs (``sdf.surfaces``) with
multi-scale textures: ridges of several periods and profiles, ridges with a grain, two ridge
periods superposed, crosshatch knurls, studs, grains (sand paper, stone) and mosaics (a coarse tile
layout with fine tile and cement textures). Some are deliberately similar (sine vs square 2 mm
ridges, sine vs triangle 3 mm ridges, studs with and without a grain).

Surfaces (:func:`plan_surfaces`): one per material, plus a second instance of the materials in
:data:`SECOND_INSTANCES` (9; random textures, so the second instance has a different relief seed),
26 in all. Every surface has its own colour and baked albedo pattern (the second instance of a
material has a clearly different hue), which only the camera sees. :func:`region_starts` places
the ``n_regions`` parallel stroke lines of every surface.

Pure planning (numpy only, no simulation): :func:`diagrams.tactile.build_dataset` simulates the
strokes and images of a plan and caches them.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 6.4.1.
"""

from __future__ import annotations

import colorsys
import dataclasses as dc
import hashlib
import json

import numpy as np

__all__ = [
    "DATASET_KIND",
    "DATASET_MATERIALS",
    "SCHEMA_VERSION",
    "SECOND_INSTANCES",
    "DatasetConfig",
    "plan_surfaces",
    "region_starts",
]

DATASET_KIND = "TactileMaterialsDataset"
SCHEMA_VERSION = 2


def _layers(*layers: dict) -> dict:
    return {"layers": list(layers)}


#: name -> (kind, params) of the 17 materials (SI units; see ``sdf.heightfields``).
DATASET_MATERIALS: dict[str, tuple[str, dict]] = {
    "ridges_2mm": ("ridges", {"period": 2e-3, "depth": 3e-4}),
    "ridges_2mm_square": ("ridges", {"period": 2e-3, "depth": 3e-4, "profile": "square"}),
    "ridges_3mm": ("ridges", {"period": 3e-3, "depth": 3e-4}),
    "ridges_3mm_triangle": ("ridges", {"period": 3e-3, "depth": 3.5e-4, "profile": "triangle"}),
    "ridges_5mm_grain": ("layered", _layers(
        {"kind": "ridges", "period": 5e-3, "depth": 4e-4},
        {"kind": "grains", "rms": 2.5e-5, "correlation_length": 3e-4})),
    "ridges_dual": ("layered", _layers(
        {"kind": "ridges", "period": 1.5e-3, "depth": 1.5e-4},
        {"kind": "ridges", "period": 4.5e-3, "depth": 3e-4})),
    "corduroy_angled": ("layered", _layers(
        {"kind": "ridges", "period": 3e-3, "depth": 3e-4, "angle": 0.6},
        {"kind": "grains", "rms": 1.5e-5, "correlation_length": 3e-4})),
    "knurl": ("crosshatch", {"period": 2.5e-3, "depth": 3e-4}),
    "knurl_coarse_grain": ("layered", _layers(
        {"kind": "crosshatch", "period": 4e-3, "depth": 4e-4, "angle": 0.5},
        {"kind": "grains", "rms": 2e-5, "correlation_length": 3e-4})),
    "studs": ("bumps", {"spacing": 3e-3, "radius": 1e-3, "height": 4e-4}),
    "studs_large": ("bumps", {"spacing": 5e-3, "radius": 2e-3, "height": 5e-4}),
    "studs_on_grain": ("layered", _layers(
        {"kind": "bumps", "spacing": 3e-3, "radius": 1e-3, "height": 3e-4},
        {"kind": "grains", "rms": 4e-5, "correlation_length": 4e-4})),
    "sandpaper_fine": ("grains", {"rms": 3e-5, "correlation_length": 3e-4}),
    "sandpaper_coarse": ("grains", {"rms": 8e-5, "correlation_length": 6e-4}),
    "stone": ("layered", _layers(
        {"kind": "grains", "rms": 1.2e-4, "correlation_length": 1.2e-3},
        {"kind": "grains", "rms": 2.5e-5, "correlation_length": 3e-4})),
    "mosaic": ("mosaic", {"tile_size": 1e-2}),
    "mosaic_small_tiles": ("mosaic", {"tile_size": 5e-3, "cement_width": 1e-3,
                                      "running_bond": False, "tile_rms": 4e-5}),
}

#: Materials with a second surface instance (random reliefs: a new seed gives a new relief).
SECOND_INSTANCES: tuple[str, ...] = (
    "ridges_5mm_grain", "corduroy_angled", "knurl_coarse_grain", "studs", "studs_large",
    "studs_on_grain", "sandpaper_coarse", "stone", "mosaic",
)


@dc.dataclass(frozen=True)
class DatasetConfig:
    """Everything that defines a data set (lengths in metres, times in seconds, forces in N).

    ``n_repeats`` strokes are made on every line (the robot strokes each learned line that many
    times). The simulated contact is deterministic, so the repeats of a line share one simulated
    contact signal and differ by the robot's own vibrations (a new draw per stroke), as repeated
    strokes of a robot on the same line differ mostly by what the robot itself adds.

    ``processes`` only changes how fast it is made, not what is made (not part of :meth:`key`).
    """

    materials: tuple[str, ...] = tuple(DATASET_MATERIALS)
    second_instances: tuple[str, ...] = SECOND_INSTANCES
    n_regions: int = 5
    region_spacing: float = 7e-3
    n_repeats: int = 1
    plate_size: tuple[float, float] = (0.06, 0.04)
    plate_resolution: float = 2.5e-4
    stroke_length: float = 0.03
    stroke_speed: float = 0.06
    press_depth: float = 1e-3
    approach_height: float = 3e-4
    press_time: float = 0.03
    settle_time: float = 0.03
    hum_hz_range: tuple[float, float] = (80.0, 160.0)
    hum_amplitudes: tuple[float, ...] = (0.008, 0.004, 0.002)
    broadband_std: float = 0.002
    noise_scale_range: tuple[float, float] = (0.5, 1.5)
    n_images: int = 4
    image_pixels: int = 160
    image_view_size: float = 0.024
    light_intensity_range: tuple[float, float] = (0.8, 2.2)
    albedo_variation_range: tuple[float, float] = (0.1, 0.35)
    seed: int = 0
    processes: int = 2

    def __post_init__(self):
        unknown = [m for m in self.materials if m not in DATASET_MATERIALS]
        if unknown or not self.materials:
            raise ValueError(f"materials must be names in DATASET_MATERIALS, unknown: {unknown}")
        extra = [m for m in self.second_instances if m not in self.materials]
        if extra:
            raise ValueError(f"second_instances must be among materials, got {extra}")
        for name in ("n_regions", "n_repeats", "n_images", "image_pixels", "processes"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")
        for name in ("region_spacing", "plate_resolution", "stroke_length", "stroke_speed",
                     "press_depth", "approach_height", "press_time", "image_view_size"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        half_span = 0.5 * (self.n_regions - 1) * self.region_spacing
        if half_span + 4e-3 > 0.5 * self.plate_size[1]:
            raise ValueError(
                f"n_regions * region_spacing ({self.n_regions} x {self.region_spacing:g} m) "
                f"does not fit across the plate (plate_size[1] = {self.plate_size[1]:g} m)"
            )
        if self.stroke_length + 8e-3 > self.plate_size[0]:
            raise ValueError(
                f"stroke_length ({self.stroke_length:g} m) must be at least 8 mm shorter "
                f"than plate_size[0] ({self.plate_size[0]:g} m)"
            )
        if self.image_view_size * np.sqrt(2) > min(self.plate_size):
            raise ValueError("image_view_size * sqrt(2) must fit inside the plate")

    @classmethod
    def small(cls, seed: int = 0, processes: int = 2) -> DatasetConfig:
        """The small data set of the tests.

        4 materials (two with a second instance: 6 surfaces) x 3 regions, 1.5 cm strokes on
        4 x 3 cm plates, 2 images of 96 px per surface.

        Examples
        --------
        >>> from diagrams.tactile import DatasetConfig, plan_surfaces
        >>> config = DatasetConfig.small()
        >>> [s["material_name"] for s in plan_surfaces(config)]
        ['ridges_2mm', 'studs', 'sandpaper_coarse', 'mosaic', 'studs', 'mosaic']
        >>> config.n_stroke_samples  # 15 mm at 60 mm/s, 5 kHz
        1250
        """
        return cls(
            materials=("ridges_2mm", "studs", "sandpaper_coarse", "mosaic"),
            second_instances=("studs", "mosaic"),
            n_regions=3,
            plate_size=(0.04, 0.03),
            image_view_size=0.02,
            stroke_length=0.015,
            n_images=2,
            image_pixels=96,
            seed=seed,
            processes=processes,
        )

    def to_dict(self) -> dict:
        """The fields that define the data (JSON-able; ``processes`` left out)."""
        d = dc.asdict(self)
        d.pop("processes")
        if d["n_repeats"] == 1:  # the default: earlier data sets keep their keys
            d.pop("n_repeats")
        return d

    def key(self) -> str:
        """A 12-hex-digit hash of everything that defines the data (and the generator version)."""
        text = json.dumps({"v": SCHEMA_VERSION, **self.to_dict()}, sort_keys=True, default=float)
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    @property
    def n_stroke_samples(self) -> int:
        """Samples per stroke kept: the constant-speed part at 5 kHz."""
        return int(round(self.stroke_length / self.stroke_speed * 5000.0))


# --------------------------------------------------------------------------- plan
def plan_surfaces(config: DatasetConfig) -> list[dict]:
    """The surfaces of a data set, each a JSON-able dict.

    Keys: ``surface``, ``material`` (label), ``material_name``, ``instance`` (0 or 1), ``kind``,
    ``params``, ``relief_seed``, ``color`` (RGB), ``albedo_variation``, ``texture_seed`` and
    ``seed`` (of its strokes and images).
    """
    rng = np.random.default_rng([config.seed, 6401])
    surfaces = []
    base_hue = rng.uniform(0, 1, len(config.materials))
    jobs = [(m, 0) for m in range(len(config.materials))]
    jobs += [(config.materials.index(name), 1) for name in config.second_instances]
    for sid, (mid, inst) in enumerate(jobs):
        name = config.materials[mid]
        kind, params = DATASET_MATERIALS[name]
        hue = (base_hue[mid] + (0.5 if inst else 0.0) + rng.uniform(-0.05, 0.05)) % 1.0
        sat = rng.uniform(0.3, 0.8)
        val = rng.uniform(0.45, 0.95) if inst == 0 else rng.uniform(0.35, 0.7)
        surfaces.append({
            "surface": sid,
            "material": mid,
            "material_name": name,
            "instance": inst,
            "kind": kind,
            "params": params,
            "relief_seed": int(1000 * config.seed + 10 * mid + inst + 1),
            "color": [round(c, 4) for c in colorsys.hsv_to_rgb(hue, sat, val)],
            "albedo_variation": float(rng.uniform(*config.albedo_variation_range)),
            "texture_seed": int(rng.integers(0, 2**31)),
            "seed": int(rng.integers(0, 2**31)),
        })
    return surfaces


def region_starts(config: DatasetConfig) -> list[tuple[float, float]]:
    """Starts (plate frame, m) of the ``n_regions`` learned stroke lines.

    The lines are ``region_spacing`` apart and centred on the plate.

    Examples
    --------
    >>> from diagrams.tactile import DatasetConfig, region_starts
    >>> region_starts(DatasetConfig.small())
    [(-0.0075, -0.007), (-0.0075, 0.0), (-0.0075, 0.007)]
    """
    ys = (np.arange(config.n_regions) - 0.5 * (config.n_regions - 1)) * config.region_spacing
    return [(-0.5 * config.stroke_length, float(y)) for y in ys]
