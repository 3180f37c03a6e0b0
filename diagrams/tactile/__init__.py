"""The tactile bench: strokes, the material data set, camera, classification."""

from diagrams.tactile._classification import (
    ClassifiedStroke,
    build_classified_stroke,
    dataset_stroke,
    held_out_starts,
    heldout_stroke_dataset,
    robot_noise,
    run_classified_stroke,
    stroke_signal,
    surface_plate,
)
from diagrams.tactile._dataset import (
    build_dataset,
    default_path,
    load_tactile_dataset,
    plot_dataset,
    robot_vibration,
    simulate_surface,
)
from diagrams.tactile._dataset_plan import (
    DATASET_KIND,
    DATASET_MATERIALS,
    SCHEMA_VERSION,
    SECOND_INSTANCES,
    DatasetConfig,
    plan_surfaces,
    region_starts,
)
from diagrams.tactile._stroke import (
    StrokeConfig,
    StrokeResult,
    StrokeRig,
    pin_offset,
    run_stroke,
    stroke_poses,
    stroke_scenario,
)
from diagrams.tactile._surface_camera import (
    CameraConfig,
    render_plate_images,
    to_grayscale,
)

__all__ = [
    "CameraConfig",
    "ClassifiedStroke",
    "DATASET_KIND",
    "DATASET_MATERIALS",
    "DatasetConfig",
    "SCHEMA_VERSION",
    "SECOND_INSTANCES",
    "StrokeConfig",
    "StrokeResult",
    "StrokeRig",
    "build_classified_stroke",
    "build_dataset",
    "dataset_stroke",
    "default_path",
    "held_out_starts",
    "heldout_stroke_dataset",
    "load_tactile_dataset",
    "pin_offset",
    "plan_surfaces",
    "plot_dataset",
    "region_starts",
    "render_plate_images",
    "robot_noise",
    "robot_vibration",
    "run_classified_stroke",
    "run_stroke",
    "simulate_surface",
    "stroke_poses",
    "stroke_scenario",
    "stroke_signal",
    "surface_plate",
    "to_grayscale",
]
