"""The noiseless vibration sensor built from Drake C++ primitives (no Python in the loop).

:class:`systems.tactile.VibrationSensor` (the sensor of [1]_) runs its filter in a Python
discrete update, whose dispatch, input evaluation and small-array numpy work are paid at every
sample (every plant step in ``bimanual_box``). Without robot or sensor noise the sensor is linear
and time-invariant, so the same model is one discrete ``LinearSystem`` whose state is the filter
state followed by the window as a shift register:

``x+ = A_k x + B_k u``, ``b+_i = b_{i+1}`` (``i < N-1``), ``b+_{N-1} = C x + D u = y``,

with ``[A_k, B_k; C, D]`` the matrix of :func:`systems.tactile.discrete_sensor_matrix`
and ``u = a . F`` (a C++ ``MatrixGain``). The outputs are the last written sample (``y`` of the
latest update, like ``VibrationSensor``'s ``vibration.signal``) and the window oldest first, so
both implementations give the same numbers (same matrix, same order of operations up to the
floating-point summation order of one dense product).

Only the linear sensing of a fixed axis is supported (``|F|`` is not linear, noise tables are not
primitives): :func:`make_vibration_sensor` picks this diagram when it applies and the Python
system otherwise.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 6.4.1.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, LinearSystem, MatrixGain

from models.validation import check_array, check_positive
from systems.tactile._vibration_sensor import (
    RobotNoise,
    SensorParameters,
    VibrationSensor,
    discrete_sensor_matrix,
)

__all__ = ["linear_sensor_matrices", "make_linear_vibration_sensor", "make_vibration_sensor"]


def linear_sensor_matrices(
    params: SensorParameters, period: float, window: int, oversample: int = 4
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space ``(A, B, C, D)`` of the sensor with its window as a shift register.

    Parameters
    ----------
    params : SensorParameters
        Sensor model.
    period : float
        Sample period (s).
    window : int
        Window length ``N`` (samples).
    oversample : int
        Filter sub-steps per sample, as in ``discrete_sensor_matrix``.

    Returns
    -------
    A : ndarray, shape (n + N, n + N)
    B : ndarray, shape (n + N, 1)
    C : ndarray, shape (1 + N, n + N)
        Output rows: the last sample, then the window oldest first.
    D : ndarray, shape (1 + N, 1)
        Zero (no direct feedthrough).
    """
    if int(window) != window or window < 1:
        raise ValueError(f"window must be an integer >= 1, got {window!r}")
    M = discrete_sensor_matrix(params, period, oversample)
    n = M.shape[0] - 1
    N = int(window)
    A = np.zeros((n + N, n + N))
    B = np.zeros((n + N, 1))
    A[:n, :n] = M[:n, :n]
    B[:n, 0] = M[:n, n]
    for i in range(N - 1):
        A[n + i, n + i + 1] = 1.0
    A[n + N - 1, :n] = M[n, :n]
    B[n + N - 1, 0] = M[n, n]
    C = np.zeros((1 + N, n + N))
    C[0, n + N - 1] = 1.0
    C[1:, n:] = np.eye(N)
    return A, B, C, np.zeros((1 + N, 1))


def make_linear_vibration_sensor(
    rate_hz: float,
    window_seconds: float = 0.05,
    params: SensorParameters | None = None,
    axis: object = (0.0, 0.0, 1.0),
    oversample: int = 4,
    name: str = "vibration_sensor",
) -> Diagram:
    """The noiseless sensor as a ``Diagram`` of C++ primitives (see the module docstring).

    Parameters
    ----------
    rate_hz, window_seconds, params, oversample
        As in ``VibrationSensor``.
    axis : array_like, shape (3,)
        World-frame sensing axis (normalised); must be given (``|F|`` is not linear).
    name : str
        Diagram name.

    Returns
    -------
    Diagram
        Input ``pin.contact_force`` (3, newtons); outputs ``vibration.signal`` (1) and
        ``vibration.window`` (N samples, oldest first), as ``VibrationSensor``.

    Examples
    --------
    The same numbers as the Python ``VibrationSensor`` for a 1 N press held from t = 0:

    >>> import numpy as np
    >>> from pydrake.systems.analysis import Simulator
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from pydrake.systems.primitives import ConstantVectorSource
    >>> from systems.tactile import VibrationSensor, make_linear_vibration_sensor
    >>> windows = []
    >>> for make in (make_linear_vibration_sensor, VibrationSensor):
    ...     builder = DiagramBuilder()
    ...     sensor = builder.AddSystem(make(5000.0, 0.01))
    ...     press = builder.AddSystem(ConstantVectorSource([0.0, 0.0, 1.0]))
    ...     builder.Connect(press.get_output_port(), sensor.GetInputPort("pin.contact_force"))
    ...     simulator = Simulator(builder.Build())
    ...     _ = simulator.AdvanceTo(0.01)
    ...     context = sensor.GetMyContextFromRoot(simulator.get_context())
    ...     windows.append(sensor.GetOutputPort("vibration.window").Eval(context).copy())
    >>> sensor.get_name(), windows[0].shape
    ('vibration_sensor', (50,))
    >>> bool(np.allclose(windows[0], windows[1], rtol=0, atol=1e-12))
    True
    """
    rate_hz = float(check_positive(rate_hz, "rate_hz"))
    window_seconds = float(check_positive(window_seconds, "window_seconds"))
    window = int(round(window_seconds * rate_hz))
    if window < 1:
        raise ValueError(
            f"window_seconds * rate_hz must give at least one sample, got {window_seconds} s"
        )
    if axis is None:
        raise ValueError("axis must be a 3-vector for the linear sensor (|F| is not linear)")
    a = check_array(axis, "axis", shape=(3,))
    norm = float(np.linalg.norm(a))
    if not norm > 0:
        raise ValueError("axis must be a non-zero 3-vector")
    A, B, C, D = linear_sensor_matrices(params or SensorParameters(), 1.0 / rate_hz, window,
                                        oversample)
    builder = DiagramBuilder()
    project = builder.AddSystem(MatrixGain((a / norm).reshape(1, 3)))
    project.set_name("axis")
    filt = builder.AddSystem(LinearSystem(A, B, C, D, 1.0 / rate_hz))
    filt.set_name("filter_and_window")
    split = builder.AddSystem(Demultiplexer([1, window]))
    split.set_name("split")
    builder.Connect(project.get_output_port(), filt.get_input_port())
    builder.Connect(filt.get_output_port(), split.get_input_port())
    builder.ExportInput(project.get_input_port(), "pin.contact_force")
    builder.ExportOutput(split.get_output_port(0), "vibration.signal")
    builder.ExportOutput(split.get_output_port(1), "vibration.window")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def make_vibration_sensor(
    rate_hz: float,
    window_seconds: float = 0.05,
    params: SensorParameters | None = None,
    robot_noise: RobotNoise | None = None,
    axis: object | None = (0.0, 0.0, 1.0),
    oversample: int = 4,
    name: str = "vibration_sensor",
):
    """The cheapest implementation of the sensor for these options.

    Without robot noise, sensor noise or ``|F|`` sensing (``axis=None``): the C++ diagram of
    :func:`make_linear_vibration_sensor`; otherwise the Python ``VibrationSensor`` (which also has
    the ``robot.vibration`` input). Both have the input ``pin.contact_force`` and the outputs
    ``vibration.signal`` and ``vibration.window``. The parameters are those of
    ``VibrationSensor``.

    Returns
    -------
    Diagram or VibrationSensor

    Examples
    --------
    >>> from systems.tactile import RobotNoise, make_vibration_sensor
    >>> type(make_vibration_sensor(1000.0)).__name__
    'Diagram'
    >>> type(make_vibration_sensor(1000.0, robot_noise=RobotNoise())).__name__
    'VibrationSensor'
    >>> type(make_vibration_sensor(1000.0, axis=None)).__name__
    'VibrationSensor'
    """
    params = params or SensorParameters()
    if robot_noise is None and params.noise_std == 0 and axis is not None:
        return make_linear_vibration_sensor(rate_hz, window_seconds, params, axis, oversample, name)
    return VibrationSensor(rate_hz, window_seconds, params, robot_noise, axis, oversample, name)
