"""A textured plate under an xyz gantry's compliant pin: the vibration sensor's test rig.

A minimal alternative to the ``tactile_bench`` station (no arm): the pin's carriage follows a
constant-speed x trajectory on PD-actuated prismatic joints while its weight loads it on a free
z joint, so that the sensor model's spectra can be checked against ``speed / period`` on plates
with known ridges (:func:`sinusoidal_ridges`). Used by the vibration-sensor tests and
``benchmarks/vibration_spectra.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from models.validation import check_positive_scalar, check_scalar
from systems.contact import PinContactForce
from systems.tactile import RobotNoise, VibrationSensor

__all__ = ["gantry_sdf", "gantry_stroke", "ridge_plate", "sinusoidal_ridges"]


def sinusoidal_ridges(period: float, amplitude: float = 3e-5) -> Callable[[np.ndarray], np.ndarray]:
    """Height field ``z(x) = amplitude cos(2 pi x / period)`` of ridges along y (m)."""
    return lambda x: amplitude * np.cos(2 * np.pi * x / period)


def ridge_plate(path: Path, heights: Callable[[np.ndarray], np.ndarray], length: float = 0.05,
                width: float = 0.004, dx: float = 5e-5, thickness: float = 0.005) -> Path:
    """A watertight rigid plate whose top is ``z = heights(x)`` (ridges along y), as OBJ.

    Parameters
    ----------
    path : Path
        The ``.obj`` file written.
    heights : callable
        ``heights(x (nx, 3)) -> z`` of the same shape, m.
    length, width : float
        The plate's extent along x and y, m (centred on the origin).
    dx : float
        Grid spacing along x, m.
    thickness : float
        From z = 0 down to the flat bottom, m.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If a size is not positive or the relief reaches down to the bottom.
    """
    for arg, value in (("length", length), ("width", width), ("dx", dx),
                       ("thickness", thickness)):
        check_positive_scalar(value, arg)
    x = np.linspace(-length / 2, length / 2, int(round(length / dx)) + 1)
    y = np.array([-width / 2, 0.0, width / 2])
    X, Y = np.meshgrid(x, y, indexing="ij")
    nx, ny = X.shape
    z = np.asarray(heights(X), float)
    if z.shape != X.shape or not np.all(np.isfinite(z)) or z.min() <= -thickness:
        raise ValueError(f"heights must map the (nx, 3) grid to finite heights above the bottom "
                         f"at -thickness = {-thickness} m, got shape {z.shape}, lowest "
                         f"{np.nanmin(z) if z.size else float('nan')} m")
    top = np.column_stack([X.ravel(), Y.ravel(), z.ravel()])
    bottom = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, -thickness)])
    idx = np.arange(nx * ny).reshape(nx, ny)
    off = nx * ny
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = [np.column_stack([a, b, c]), np.column_stack([a, c, d]),
             np.column_stack([a, c, b]) + off, np.column_stack([a, d, c]) + off]
    for edge in (idx[:, 0], idx[::-1, -1], idx[0, ::-1], idx[-1, :]):
        e0, e1 = edge[:-1], edge[1:]
        faces += [np.column_stack([e0, e0 + off, e1 + off]), np.column_stack([e0, e1 + off, e1])]
    mesh = trimesh.Trimesh(np.vstack([top, bottom]), np.vstack(faces), process=True)
    trimesh.repair.fix_normals(mesh)
    if not mesh.is_watertight:
        raise ValueError("heights must give a watertight plate")
    mesh.export(path)
    return path


def gantry_sdf(plate_uri: str, pin_radius: float, pin_mass: float) -> str:
    """SDFormat of a rigid textured plate and an xyz gantry: x, y PD-actuated, z free (the pin's
    weight loads it). The pin tip is a compliant hydroelastic sphere (modulus 1e7 Pa, as
    ``sdf/hand.sdf``) of ``pin_radius`` (m) on a ``pin_mass`` (kg) carriage; ``plate_uri`` is
    the plate's mesh, relative to the SDFormat file."""
    inertial = ("<inertial><mass>{m}</mass><inertia><ixx>{i}</ixx><iyy>{i}</iyy><izz>{i}</izz>"
                "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")
    mu = "<drake:mu_dynamic>0.3</drake:mu_dynamic><drake:mu_static>0.3</drake:mu_static>"
    pd = '<drake:controller_gains p="5000" d="200"/>'
    return f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="gantry">
 <link name="plate"><collision name="c"><geometry><mesh><uri>{plate_uri}</uri></mesh></geometry>
  <drake:proximity_properties><drake:rigid_hydroelastic/>{mu}</drake:proximity_properties>
 </collision></link>
 <joint name="plate_weld" type="fixed"><parent>world</parent><child>plate</child></joint>
 <link name="x_carriage">{inertial.format(m=0.5, i=1e-4)}</link>
 <link name="y_carriage">{inertial.format(m=0.5, i=1e-4)}</link>
 <link name="pin">{inertial.format(m=pin_mass, i=1e-6)}
  <collision name="tip"><geometry><sphere><radius>{pin_radius}</radius></sphere></geometry>
   <drake:proximity_properties><drake:compliant_hydroelastic/>
    <drake:hydroelastic_modulus>1e7</drake:hydroelastic_modulus>
    <drake:mesh_resolution_hint>{pin_radius}</drake:mesh_resolution_hint>
    <drake:relaxation_time>0.001</drake:relaxation_time>{mu}
   </drake:proximity_properties></collision></link>
 <joint name="x" type="prismatic"><parent>world</parent><child>x_carriage</child>
  <axis><xyz>1 0 0</xyz><limit><effort>100</effort></limit></axis>{pd}</joint>
 <joint name="y" type="prismatic"><parent>x_carriage</parent><child>y_carriage</child>
  <axis><xyz>0 1 0</xyz><limit><effort>100</effort></limit></axis>{pd}</joint>
 <joint name="z" type="prismatic"><parent>y_carriage</parent><child>pin</child>
  <axis><xyz>0 0 1</xyz><limit><effort>0</effort></limit><dynamics><damping>0.2</damping>
  </dynamics></axis></joint>
</model></sdf>"""


def gantry_stroke(directory: Path, name: str, heights: Callable[[np.ndarray], np.ndarray], *,
                  speed: float = 0.1, dt: float = 2e-4, rate: float = 5000.0,
                  duration: float = 0.4, settle: float = 0.05, pin_radius: float = 0.001,
                  pin_mass: float = 0.05, robot_noise: RobotNoise | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drag the gantry's pin across a :func:`ridge_plate` at constant speed.

    The plate and its model are written to ``directory`` as ``<name>.obj`` / ``<name>.sdf``;
    the plant (SAP, hydroelastic with fallback, polygons, step ``dt``) feeds the pin's contact
    force (:class:`systems.contact.PinContactForce`) to a
    :class:`systems.tactile.VibrationSensor` at ``rate`` (Hz). The pin starts just above the
    plate's highest point and rests ``settle`` s (the carriage commanded to stand still), then
    is commanded along +x at ``speed`` (m/s) for ``duration`` s.

    Returns
    -------
    t : ndarray, shape (n,)
        Sample times, s.
    signal : ndarray, shape (n,)
        The sensor's ``vibration.signal``.
    force : ndarray, shape (3, n)
        The pin's contact force, N (world frame).

    Raises
    ------
    ValueError
        If ``speed``, ``dt``, ``rate``, ``duration``, ``pin_radius`` or ``pin_mass`` is not
        positive or ``settle`` is negative.
    """
    for arg, value in (("speed", speed), ("dt", dt), ("rate", rate), ("duration", duration),
                       ("pin_radius", pin_radius), ("pin_mass", pin_mass)):
        check_positive_scalar(value, arg)
    check_scalar(settle, "settle", low=0.0)
    directory = Path(directory)
    # the plate spans the stroke plus 5 mm at each end
    length = speed * duration + 0.01
    plate = ridge_plate(directory / f"{name}.obj", heights, length=length)
    grid = np.linspace(-length / 2, length / 2, 2001)
    sdf_path = directory / f"{name}.sdf"
    sdf_path.write_text(gantry_sdf(plate.name, pin_radius, pin_mass))
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=dt,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        contact_surface_representation="polygon",
    )
    plant, _ = AddMultibodyPlant(config, builder)
    model = Parser(plant).AddModels(str(sdf_path))[0]
    plant.Finalize()
    x0 = -0.5 * speed * duration
    # desired [x, y] and their derivative: at rest until `settle`, then `speed` along x
    knots = np.array([[x0, x0, x0 + speed * duration], [0.0, 0.0, 0.0]])
    source = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.FirstOrderHold([0.0, settle, settle + duration], knots),
        output_derivative_order=1))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(model))
    pin_force = builder.AddSystem(PinContactForce(plant, "pin"))
    builder.Connect(plant.get_contact_results_output_port(),
                    pin_force.get_contact_results_input_port())
    sensor = builder.AddSystem(VibrationSensor(rate, robot_noise=robot_noise))
    builder.Connect(pin_force.get_output_port(), sensor.GetInputPort("pin.contact_force"))
    signal_log = LogVectorOutput(sensor.GetOutputPort("vibration.signal"), builder, 1.0 / rate)
    force_log = LogVectorOutput(pin_force.get_output_port(), builder, 1.0 / rate)
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), model,
                       [x0, 0.0, pin_radius + float(np.max(heights(grid)))])
    sim.AdvanceTo(settle + duration)
    t = signal_log.FindLog(root).sample_times()
    return t, signal_log.FindLog(root).data()[0], force_log.FindLog(root).data()
