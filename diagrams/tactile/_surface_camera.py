"""Grayscale images of a textured plate from Drake ``RgbdSensor`` cameras (the vision side of [1]_).

A camera looks straight down at the plate's top centre; the relief shows under a *raking*
directional light (low elevation), and what the camera sees also depends on things touch does not
feel: the plate's colour and its baked albedo pattern (``map_Kd``, see
:func:`sdf.surfaces.write_surface_sdf`), the light's intensity and the camera's in-plane rotation.
Each image gets its own VTK render engine (its own light) and its own camera in one
``SceneGraph``; rendering is headless (``RenderEngineVtkParams(backend="EGL")``).

Only the plate's visual mesh is registered (no ``MultibodyPlant``, no collision geometry), so a
scene costs the mesh load plus one render per image.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 6.4.1.
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    GeometryInstance,
    LightParameter,
    MakeRenderEngineVtk,
    Mesh,
    PerceptionProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    SceneGraph,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from models.validation import check_array, check_positive

__all__ = ["CameraConfig", "render_plate_images", "to_grayscale"]

#: ITU-R BT.601 luma weights (R, G, B).
_LUMA = np.array([0.299, 0.587, 0.114])


@dc.dataclass(frozen=True)
class CameraConfig:
    """A downward camera over the plate centre (lengths in metres, angles in degrees).

    Attributes
    ----------
    pixels : int
        Image width and height.
    view_size : float
        Side of the square area of the plate seen (keep ``view_size * sqrt(2)`` inside the plate
        so that every in-plane rotation sees only the plate).
    distance : float
        Height of the camera above the plate's top.
    light_elevation_deg : float
        Elevation of the directional light above the plate (low = raking).
    light_azimuth_deg : float
        Azimuth of the light in the world frame (0 = travelling along +x).
    """

    pixels: int = 160
    view_size: float = 0.024
    distance: float = 0.12
    light_elevation_deg: float = 25.0
    light_azimuth_deg: float = 30.0

    def __post_init__(self):
        if int(self.pixels) != self.pixels or self.pixels < 8:
            raise ValueError(f"pixels must be an integer >= 8, got {self.pixels!r}")
        check_positive(self.view_size, "view_size")
        check_positive(self.distance, "distance")
        if not 0.0 < self.light_elevation_deg <= 90.0:
            raise ValueError(
                f"light_elevation_deg must be in (0, 90], got {self.light_elevation_deg}"
            )

    @property
    def fov_y(self) -> float:
        """Vertical field of view, rad."""
        return 2.0 * float(np.arctan(0.5 * self.view_size / self.distance))


def to_grayscale(rgba: np.ndarray) -> np.ndarray:
    """Luma of an ``(H, W, 3 or 4)`` uint8 image, ``(H, W)`` uint8.

    Examples
    --------
    >>> import numpy as np
    >>> from diagrams.tactile import to_grayscale
    >>> to_grayscale(np.array([[[255, 0, 0, 255], [255, 255, 255, 255]]], dtype=np.uint8))
    array([[ 76, 255]], dtype=uint8)
    """
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] < 3:
        raise ValueError(f"rgba must have shape (H, W, 3 or 4), got {rgba.shape}")
    return np.clip(np.rint(rgba[..., :3].astype(float) @ _LUMA), 0, 255).astype(np.uint8)


def _light(config: CameraConfig, intensity: float) -> LightParameter:
    el = np.radians(config.light_elevation_deg)
    az = np.radians(config.light_azimuth_deg)
    direction = [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)]
    return LightParameter(
        type="directional", frame="world", intensity=float(intensity), direction=direction
    )


def render_plate_images(
    visual_obj: str | Path,
    yaws_deg,
    light_intensities,
    config: CameraConfig | None = None,
    diffuse=None,
) -> np.ndarray:
    """Render one grayscale image per (camera yaw, light intensity).

    Parameters
    ----------
    visual_obj : str or Path
        The plate's visual mesh (``<stem>_visual.obj`` next to its ``.sdf``), in the plate frame
        (top centre at the origin, z up); a ``.mtl`` with ``map_Kd`` next to it gives its colour.
    yaws_deg : array_like, shape (n,)
        In-plane rotation of each camera about the vertical axis, degrees.
    light_intensities : array_like, shape (n,)
        Intensity of each image's directional light (1 = Drake's default).
    config : CameraConfig, optional
        Camera and light geometry.
    diffuse : sequence of 3 float, optional
        Diffuse RGB in [0, 1] for an untextured mesh (a ``map_Kd`` overrides it).

    Returns
    -------
    numpy.ndarray, shape (n, pixels, pixels), uint8
        Grayscale (luma) images.
    """
    config = config or CameraConfig()
    yaws = check_array(yaws_deg, "yaws_deg", ndim=1)
    intensities = check_array(light_intensities, "light_intensities", shape=(len(yaws),))
    check_positive(intensities, "light_intensities")
    path = Path(visual_obj)
    if not path.is_file():
        raise ValueError(f"visual_obj: no such file {path}")

    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph())
    scene_graph.set_name("scene_graph")
    source = scene_graph.RegisterSource("surface_camera")
    geometry = scene_graph.RegisterAnchoredGeometry(
        source, GeometryInstance(RigidTransform(), Mesh(str(path)), "plate_visual")
    )
    props = PerceptionProperties()
    props.AddProperty("label", "id", RenderLabel(1))
    if diffuse is not None:
        from pydrake.geometry import Rgba

        rgb = check_array(diffuse, "diffuse", shape=(3,))
        props.AddProperty("phong", "diffuse", Rgba(*rgb, 1.0))
    sensors = []
    for k, (yaw, intensity) in enumerate(zip(yaws, intensities, strict=True)):
        name = f"vtk_{k}"
        scene_graph.AddRenderer(
            name,
            MakeRenderEngineVtk(
                RenderEngineVtkParams(
                    backend="EGL",
                    lights=[_light(config, intensity)],
                    default_clear_color=[0.0, 0.0, 0.0],
                )
            ),
        )
        core = RenderCameraCore(
            name,
            CameraInfo(config.pixels, config.pixels, config.fov_y),
            ClippingRange(0.01, 1.0),
            RigidTransform(),
        )
        # camera z (optical axis) down, image x along the plate's yawed x axis
        X_WC = RigidTransform(
            RollPitchYaw(np.pi, 0.0, np.radians(yaw)), [0.0, 0.0, config.distance]
        )
        sensor = builder.AddSystem(
            RgbdSensor(
                scene_graph.world_frame_id(),
                X_WC,
                ColorRenderCamera(core, False),
                DepthRenderCamera(core, DepthRange(0.011, 0.99)),
            )
        )
        sensor.set_name(f"camera_{k}")
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        sensors.append(sensor)
    scene_graph.AssignRole(source, geometry, props)
    diagram = builder.Build()
    diagram.set_name("surface_camera")
    context = diagram.CreateDefaultContext()
    images = []
    for sensor in sensors:
        image = sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(context))
        images.append(to_grayscale(np.array(image.data, copy=True)))
    return np.stack(images)
