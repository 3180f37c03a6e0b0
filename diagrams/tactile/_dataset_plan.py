"""The plan of the simulated materials data set of [1]_: materials, surfaces, protocol.

:class:`DatasetConfig` defines a data set; the protocol below fixes its stroke, signal and robot
parameters by stated physical rules, chosen before any classification was run on it (and not
changed after): :func:`protocol_numbers` recomputes every number quoted here from a config.

Materials (:data:`DATASET_MATERIALS`, 17): procedurally generated reliefs (``sdf.surfaces``) with
multi-scale textures: ridges of several periods and profiles, ridges with a grain, two ridge
periods superposed, crosshatch knurls, studs, grains (sand paper, stone) and mosaics (a coarse tile
layout with fine tile and cement textures). Some are deliberately similar (sine vs square 2 mm
ridges, sine vs triangle 3 mm ridges, studs with and without a grain). Each has a *dominant
relief period* (:data:`DOMINANT_PERIODS`: its ridge period, knurl period, stud spacing, the
coarse layer of a layered relief, the grain's correlation length, the tile pitch); their median
is 3 mm.

Surfaces (:func:`plan_surfaces`): one per material plus a second instance of the materials in
:data:`SECOND_INSTANCES` (9), 26 in all. **Every surface is a distinct object of its material's
family**: its own length scale (all lengths of the relief x U(``scale_range``)), relief amplitude
(x U(``amplitude_range``)), layout (ridge / knurl direction, ridge phase, stud jitter, random seed)
and a micro-grain of its own (rms U(``micro_grain_rms_range``), correlation length 0.3 mm x its
scale) on top, so two surfaces of one material never share a relief and no two regions of a surface
are the same patch (the micro-grain differs everywhere, also on periodic reliefs). The camera
renders the same objects (same relief, with its own colour and baked albedo pattern).

Protocol (the thesis' features: 50 ms segments, 12.5 ms overlaps, 1000 words, [1]_ 6.4.2):

1. **Stroke speed** ``stroke_speed`` = 0.24 m/s. Rule: a 50 ms segment resolves lines 20 Hz apart
   and its cepstrum sees periodicities up to 25 ms; a relief's fundamental must lie at least 4
   bins up (>= 80 Hz, its cepstral peak within the first half of the quefrency range, clear of
   the coupling high-pass at 20 Hz) for the median dominant period (3 mm): v = 80 Hz x 3 mm. The
   periodic fundamentals then span 24 Hz (10 mm tiles) to 160 Hz (1.5 mm ridges), the grains'
   (0.3-1.2 mm) 200-800 Hz, below the pin's 1 kHz resonance and the 5 kHz sensor's 2.5 kHz
   Nyquist limit.
2. **Contact** (pin 2 g on a 500 N/m spring, 2.5 mm tip sphere): preload ``press_depth`` = 2 mm
   (1 N). Rule: the force that accelerates the pin along the relief's fundamental,
   m (2 pi v / lambda)^2 depth / 2, is at most half the preload for every periodic material
   (worst: 2 mm ridges at the smallest object scale and largest amplitude, 0.24 N); and the
   preload depth + deepest relief (0.6 mm cement joints) stays inside the pin joint's 3 mm
   travel. The loss of contact (kept samples with no contact
   force) is recorded per pass and reported (``contact_loss`` in the metadata).
3. **Signal per region**: ``n_passes`` = 8 parallel passes, ``pass_spacing`` = 0.6 mm apart
   (within one 4.2 mm band: the region), each 11.2 cm long on 12 x 4.5 cm plates; after a 20 ms
   minimum-jerk speed ramp the 0.457 s of constant speed are kept, 3.65 s per region, pooled into
   one histogram (88 segments of 50 ms). Rule: as much signal per region as the generation budget
   (30 min wall on 2 cores, rule 5) and the plate layout allow: a region's band holds 8 tracks,
   and 12 cm is the longest plate under the mesh cap at the 0.25 mm grid
   (``sdf.surfaces.MAX_PLATE_TRIANGLES``: 177k triangles, ~2 s to register); at the ~2.1 CPU s
   per simulated second measured on 2 unshared cores (the in-diagram set's build) its strokes
   cost about a third of the budget (measured whole afterwards: 16.0 min wall, 3.1 CPU s per
   simulated second on 2 cores shared with short jobs). This is still below the thesis' ~17 s per
   region (450 segments), which would take ~45 min on 2 cores. (Revision: the first two protocols
   had 5.5 cm passes, 1.75 s per region, the number the budget paid for at the ~10 CPU s per
   simulated second measured then on a loaded machine; the passes were lengthened when the cost
   was measured again, before any classification was run on the longer passes.)
4. **Robot vibration** (:func:`diagrams.tactile.robot_vibration`), from the arm's simulated joint
   velocities, as a real arm's motors and gears make it: per joint a torque-ripple hum whose
   frequency follows the joint's speed (``hum_hz_per_rad_s`` cycles per radian: gear ratio 100 x 4
   pole pairs x 6 commutation steps / 2 pi ~ 380, i.e. ~100-200 Hz at the stroke's joint speeds)
   with harmonics ``hum_harmonics``, so that the same task-space movement gives nearly the same
   hum on every pass (level x U(1 -+ ``hum_level_spread``) per pass); plus joint noise (white, its
   level proportional to the summed joint speed, x a log-normal factor of spread
   ``joint_noise_spread`` per pass). Hum and joint noise carry ``hum_power_share`` and the rest of
   the robot's power at the sensor input. Level rule: at level 1 the robot vibration's rms at the
   sensor output (over all kept samples) equals the median over regions of the texture signal's
   rms (0 dB); the data set stores the texture and the level-1 robot signal apart, so the
   experiments run at 0.3x, 1x and 3x that level from one simulation
   (``models.tactile.with_robot_level``).
5. **Generation**: one work unit per surface on 2 processes, cached by content key
   (:meth:`DatasetConfig.key`); target <= 30 min wall on 2 cores.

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
    "DOMINANT_PERIODS",
    "SCHEMA_VERSION",
    "SECOND_INSTANCES",
    "DatasetConfig",
    "pass_starts",
    "plan_surfaces",
    "protocol_numbers",
    "region_starts",
    "surface_relief",
]

DATASET_KIND = "TactileMaterialsDataset"
SCHEMA_VERSION = 3
PIN_MASS = 2e-3  # kg, hand_sprung_pin.sdf
PIN_STIFFNESS = 500.0  # N/m
PIN_TRAVEL = 3e-3  # m, the pin joint's range
SENSOR_RATE = 5000.0  # Hz, tactile_bench.yaml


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

#: name -> (dominant relief period (m), its peak-to-valley depth (m) or None for random reliefs).
DOMINANT_PERIODS: dict[str, tuple[float, float | None]] = {
    "ridges_2mm": (2e-3, 3e-4), "ridges_2mm_square": (2e-3, 3e-4), "ridges_3mm": (3e-3, 3e-4),
    "ridges_3mm_triangle": (3e-3, 3.5e-4), "ridges_5mm_grain": (5e-3, 4e-4),
    "ridges_dual": (1.5e-3, 1.5e-4), "corduroy_angled": (3e-3, 3e-4), "knurl": (2.5e-3, 3e-4),
    "knurl_coarse_grain": (4e-3, 4e-4), "studs": (3e-3, 4e-4), "studs_large": (5e-3, 5e-4),
    "studs_on_grain": (3e-3, 3e-4), "sandpaper_fine": (3e-4, None),
    "sandpaper_coarse": (6e-4, None), "stone": (1.2e-3, None), "mosaic": (1e-2, 6e-4),
    "mosaic_small_tiles": (5e-3, 6e-4),
}

#: Relief parameters scaled by a surface's length scale / amplitude (see plan_surfaces).
_LENGTHS = ("period", "spacing", "radius", "correlation_length", "tile_size", "cement_width",
            "grain_length")
_AMPLITUDES = ("depth", "height", "rms", "cement_depth", "tile_rms", "cement_rms",
               "tile_height_jitter")

#: Materials with a second surface instance (random reliefs: a new seed gives a new relief).
SECOND_INSTANCES: tuple[str, ...] = (
    "ridges_5mm_grain", "corduroy_angled", "knurl_coarse_grain", "studs", "studs_large",
    "studs_on_grain", "sandpaper_coarse", "stone", "mosaic",
)


@dc.dataclass(frozen=True)
class DatasetConfig:
    """Everything that defines a data set (lengths in metres, times in seconds, forces in N).

    The defaults are the protocol of the module docstring (its rules fix them). A region is
    ``n_passes`` parallel strokes ``pass_spacing`` apart around its line; the region lines are
    ``region_spacing`` apart. Robot vibration: ``hum_*`` and ``joint_noise_spread`` (see
    :func:`diagrams.tactile.robot_vibration`). Surfaces: ``scale_range``, ``amplitude_range``,
    ``micro_grain_rms_range`` (see :func:`plan_surfaces`).

    ``processes`` only changes how fast it is made, not what is made (not part of :meth:`key`).
    """

    materials: tuple[str, ...] = tuple(DATASET_MATERIALS)
    second_instances: tuple[str, ...] = SECOND_INSTANCES
    n_regions: int = 5
    region_spacing: float = 7e-3
    n_passes: int = 8
    pass_spacing: float = 6e-4
    plate_size: tuple[float, float] = (0.12, 0.045)
    plate_resolution: float = 2.5e-4
    stroke_length: float = 0.112
    stroke_speed: float = 0.24
    press_depth: float = 2e-3
    approach_height: float = 3e-4
    press_time: float = 0.02
    settle_time: float = 0.02
    accel_time: float = 0.02
    scale_range: tuple[float, float] = (0.9, 1.1)
    amplitude_range: tuple[float, float] = (0.85, 1.15)
    micro_grain_rms_range: tuple[float, float] = (4e-6, 8e-6)
    hum_hz_per_rad_s: float = 380.0
    hum_harmonics: tuple[float, ...] = (1.0, 0.5)
    hum_level_spread: float = 0.1
    joint_noise_spread: float = 0.3
    hum_power_share: float = 0.5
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
        for name in ("n_regions", "n_passes", "n_images", "image_pixels", "processes"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")
        for name in ("region_spacing", "plate_resolution", "stroke_length", "stroke_speed",
                     "press_depth", "approach_height", "press_time", "image_view_size",
                     "hum_hz_per_rad_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        half_span = (0.5 * (self.n_regions - 1) * self.region_spacing
                     + 0.5 * (self.n_passes - 1) * self.pass_spacing)
        if half_span + 4e-3 > 0.5 * self.plate_size[1]:
            raise ValueError(
                f"n_regions * region_spacing ({self.n_regions} x {self.region_spacing:g} m) with "
                f"{self.n_passes} passes {self.pass_spacing:g} m apart does not fit across the "
                f"plate (plate_size[1] = {self.plate_size[1]:g} m)"
            )
        if self.n_passes > 1 and not (self.pass_spacing > 0 and
                                      (self.n_passes - 1) * self.pass_spacing
                                      < self.region_spacing):
            raise ValueError(f"the {self.n_passes} passes ({self.pass_spacing:g} m apart) of a "
                             f"region must fit in region_spacing ({self.region_spacing:g} m)")
        if not 0 <= self.hum_power_share <= 1:
            raise ValueError(f"hum_power_share must be in [0, 1], got {self.hum_power_share!r}")
        if not self.stroke_speed * self.accel_time / 2 < self.stroke_length:
            raise ValueError("accel_time leaves no constant-speed part of the stroke")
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

        4 materials (two with a second instance: 6 surfaces) x 3 regions of 2 passes, 3 cm
        strokes on 4 x 3 cm plates, 2 images of 96 px per surface.

        Examples
        --------
        >>> from diagrams.tactile import DatasetConfig, plan_surfaces
        >>> config = DatasetConfig.small()
        >>> [s["material_name"] for s in plan_surfaces(config)]
        ['ridges_2mm', 'studs', 'sandpaper_coarse', 'mosaic', 'studs', 'mosaic']
        >>> config.n_stroke_samples  # per pass: (30 - 2.4) mm at 0.24 m/s after the ramp, 5 kHz
        575
        """
        return cls(
            materials=("ridges_2mm", "studs", "sandpaper_coarse", "mosaic"),
            second_instances=("studs", "mosaic"),
            n_regions=3,
            n_passes=2,
            plate_size=(0.04, 0.03),
            image_view_size=0.02,
            stroke_length=0.03,
            n_images=2,
            image_pixels=96,
            seed=seed,
            processes=processes,
        )

    def to_dict(self) -> dict:
        """The fields that define the data (JSON-able; ``processes`` left out)."""
        d = dc.asdict(self)
        d.pop("processes")
        return d

    def key(self) -> str:
        """A 12-hex-digit hash of everything that defines the data (and the generator version)."""
        text = json.dumps({"v": SCHEMA_VERSION, **self.to_dict()}, sort_keys=True, default=float)
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    @property
    def n_stroke_samples(self) -> int:
        """Samples kept per pass: its constant-speed part (after the speed ramp) at 5 kHz."""
        t = (self.stroke_length - 0.5 * self.stroke_speed * self.accel_time) / self.stroke_speed
        return int(round(t * SENSOR_RATE))

    @property
    def n_region_samples(self) -> int:
        """Samples per region: ``n_passes`` passes of :attr:`n_stroke_samples`, concatenated."""
        return self.n_passes * self.n_stroke_samples


# --------------------------------------------------------------------------- plan
def _vary_layer(kind: str, params: dict, scale: float, amp: float,
                rng: np.random.Generator) -> dict:
    """One relief layer of a surface: its material's parameters at this object's scale/layout."""
    out = {}
    for k, v in params.items():
        if k in _LENGTHS:
            out[k] = float(v) * scale
        elif k in _AMPLITUDES:
            out[k] = float(v) * amp
        else:
            out[k] = v
    if kind == "ridges":
        out["angle"] = float(params.get("angle", 0.0) + rng.uniform(-0.12, 0.12))
        out["phase"] = float(rng.uniform(0.0, 2 * np.pi))
    elif kind == "crosshatch":
        out["angle"] = float(params.get("angle", np.pi / 4) * rng.uniform(0.9, 1.1))
    elif kind == "bumps":
        out["jitter"] = float(rng.uniform(0.1, 0.3))
    elif kind == "mosaic":
        out["tile_tilt"] = float(0.005 * amp)
    return {k: (round(v, 9) if isinstance(v, float) else v) for k, v in out.items()}


def surface_relief(config: DatasetConfig, kind: str, params: dict,
                   rng: np.random.Generator) -> tuple[str, dict, dict]:
    """The relief of one surface (object) of a material: ``("layered", params, object)``.

    Every length of the material's relief is multiplied by the object's scale
    (U(``scale_range``)), every height by its amplitude (U(``amplitude_range``)); its layout is
    drawn (ridge direction +-0.12 rad and phase, knurl angle x U(0.9, 1.1), stud jitter 0.1-0.3);
    a micro-grain of rms U(``micro_grain_rms_range``) and correlation length 0.3 mm x scale is
    added on top. ``object`` holds the draws (``scale``, ``amplitude``, ``micro_grain_rms``).
    """
    scale = float(rng.uniform(*config.scale_range))
    amp = float(rng.uniform(*config.amplitude_range))
    layers = params["layers"] if kind == "layered" else [{"kind": kind, **params}]
    out = []
    for layer in layers:
        lk = layer["kind"]
        out.append({"kind": lk, **_vary_layer(lk, {k: v for k, v in layer.items() if k != "kind"},
                                              scale, amp, rng)})
    grain = float(rng.uniform(*config.micro_grain_rms_range))
    out.append({"kind": "grains", "rms": round(grain, 10),
                "correlation_length": round(3e-4 * scale, 9)})
    return "layered", {"layers": out}, {"scale": scale, "amplitude": amp,
                                        "micro_grain_rms": grain}


def plan_surfaces(config: DatasetConfig) -> list[dict]:
    """The surfaces of a data set, each a JSON-able dict.

    Keys: ``surface``, ``material`` (label), ``material_name``, ``instance`` (0 or 1), ``kind``,
    ``params`` (this object's relief, :func:`surface_relief`), ``object`` (its scale, amplitude
    and micro-grain), ``relief_seed``, ``color`` (RGB), ``albedo_variation``, ``texture_seed``
    and ``seed`` (of its strokes and images).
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
        relief_rng = np.random.default_rng([config.seed, 6402, mid, inst])
        kind_s, params_s, obj = surface_relief(config, kind, params, relief_rng)
        surfaces.append({
            "surface": sid,
            "material": mid,
            "material_name": name,
            "instance": inst,
            "kind": kind_s,
            "params": params_s,
            "object": obj,
            "relief_seed": int(1000 * config.seed + 10 * mid + inst + 1),
            "color": [round(c, 4) for c in colorsys.hsv_to_rgb(hue, sat, val)],
            "albedo_variation": float(rng.uniform(*config.albedo_variation_range)),
            "texture_seed": int(rng.integers(0, 2**31)),
            "seed": int(rng.integers(0, 2**31)),
        })
    return surfaces


def region_starts(config: DatasetConfig) -> list[tuple[float, float]]:
    """Starts (plate frame, m) of the ``n_regions`` region lines (the centres of their passes).

    The lines are ``region_spacing`` apart and centred on the plate.

    Examples
    --------
    >>> from diagrams.tactile import DatasetConfig, region_starts
    >>> region_starts(DatasetConfig.small())
    [(-0.015, -0.007), (-0.015, 0.0), (-0.015, 0.007)]
    """
    ys = (np.arange(config.n_regions) - 0.5 * (config.n_regions - 1)) * config.region_spacing
    return [(-0.5 * config.stroke_length, float(y)) for y in ys]


def pass_starts(config: DatasetConfig) -> list[list[tuple[float, float]]]:
    """Per region, the starts (plate frame, m) of its ``n_passes`` parallel passes.

    Examples
    --------
    >>> from diagrams.tactile import DatasetConfig, pass_starts
    >>> [[(x, round(y, 4)) for x, y in r] for r in pass_starts(DatasetConfig.small())][0]
    [(-0.015, -0.0073), (-0.015, -0.0067)]
    """
    offsets = (np.arange(config.n_passes) - 0.5 * (config.n_passes - 1)) * config.pass_spacing
    return [[(x, float(y + o)) for o in offsets] for x, y in region_starts(config)]


def protocol_numbers(config: DatasetConfig) -> dict:
    """The numbers the protocol's rules (module docstring) are stated with, from ``config``.

    Returns
    -------
    dict
        ``median_period`` (m) and ``median_fundamental_hz`` (its fundamental at the stroke speed),
        ``fundamentals_hz`` (per material), ``preload_n``, ``worst_follow_force_n`` (the largest
        pin force m (2 pi f)^2 depth / 2 over the periodic materials, at the smallest scale and
        largest amplitude of ``scale_range`` / ``amplitude_range``), ``travel_margin`` (m: pin
        travel left at the deepest relief), ``seconds_per_region`` and ``segments_per_region``
        (50 ms segments, 12.5 ms overlaps, per pass, pooled).

    Examples
    --------
    >>> from diagrams.tactile import DatasetConfig, protocol_numbers
    >>> n = protocol_numbers(DatasetConfig())
    >>> round(n["median_fundamental_hz"]), n["preload_n"], n["segments_per_region"]
    (80, 1.0, 88)
    >>> bool(n["worst_follow_force_n"] <= 0.5 * n["preload_n"])
    True
    """
    periods = {m: DOMINANT_PERIODS[m] for m in config.materials}
    med = float(np.median([p for p, _ in periods.values()]))
    v = config.stroke_speed
    lo_scale, hi_amp = config.scale_range[0], config.amplitude_range[1]
    follow = [PIN_MASS * (2 * np.pi * v / (p * lo_scale)) ** 2 * d * hi_amp / 2
              for p, d in periods.values() if d is not None]
    seg, hop = int(round(0.05 * SENSOR_RATE)), int(round(0.0375 * SENSOR_RATE))
    n = config.n_stroke_samples
    per_pass = 1 + (n - seg) // hop if n >= seg else 0
    return {"median_period": med, "median_fundamental_hz": v / med,
            "fundamentals_hz": {m: v / p for m, (p, _) in periods.items()},
            "preload_n": PIN_STIFFNESS * config.press_depth,
            "worst_follow_force_n": float(max(follow)) if follow else 0.0,
            "travel_margin": PIN_TRAVEL - config.press_depth - 6e-4 * config.amplitude_range[1],
            "seconds_per_region": config.n_region_samples / SENSOR_RATE,
            "segments_per_region": config.n_passes * per_pass}
