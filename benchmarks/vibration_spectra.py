"""Vibration-sensor spectra of a compliant pin stroking textured plates (systems.tactile).

A 1 mm-radius compliant hydroelastic pin (1e7 Pa, 50 g load) on an xyz gantry is dragged at constant
speed over rigid trimesh plates (ridges of 2 mm and 4 mm period, 30 um amplitude, and a two-scale
texture of 3 mm + 7.5 mm ridges); the pin's contact force goes through the sensor model (pin
resonance 1 kHz, membrane 3 kHz, 20 Hz high-pass). Reported: the spectral peak against ``v / p``,
the spectral correlation between textures (magnitude spectra 0-500 Hz, Pearson), and the wall
time per simulated second. The gantry rig is the one of the vibration-sensor tests.

Usage: ``python benchmarks/vibration_spectra.py [--quick] [--output-dir DIR]``; writes
``vibration_spectra.{md,json,png}`` to ``benchmarks/results`` (or ``DIR``).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from pydrake.multibody.parsing import Parser  # noqa: E402
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource  # noqa: E402
from pydrake.trajectories import PiecewisePolynomial  # noqa: E402
from tqdm import tqdm  # noqa: E402

from systems.contact import PinContactForce  # noqa: E402
from systems.tactile import RobotNoise, VibrationSensor  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


# ------------------------------------------------------------------ the gantry rig and spectra
def spectrum(t, y, t_start):
    """Hann-windowed magnitude spectrum (16x zero-padded) of y(t >= t_start), mean removed."""
    y = y[t >= t_start]
    y = y - y.mean()
    fs = 1.0 / np.median(np.diff(t))
    nfft = 16 * int(2 ** np.ceil(np.log2(len(y))))
    S = np.abs(np.fft.rfft(y * np.hanning(len(y)), nfft))
    return np.fft.rfftfreq(nfft, 1.0 / fs), S


def spectral_peak(f, S, fmin=5.0, fmax=1000.0):
    """Frequency of the largest magnitude in [fmin, fmax]."""
    band = (f >= fmin) & (f <= fmax)
    return f[np.argmax(np.where(band, S, 0.0))]


def spectral_correlation(f, S1, S2, fmax=500.0):
    """Pearson correlation of two magnitude spectra below fmax."""
    band = f <= fmax
    return float(np.corrcoef(S1[band], S2[band])[0, 1])


def ridge_plate(path: Path, heights, length=0.05, width=0.004, dx=5e-5, thickness=0.005) -> Path:
    """A watertight rigid plate whose top is z = heights(x) (ridges along y), written as OBJ."""
    x = np.linspace(-length / 2, length / 2, int(round(length / dx)) + 1)
    y = np.array([-width / 2, 0.0, width / 2])
    X, Y = np.meshgrid(x, y, indexing="ij")
    nx, ny = X.shape
    top = np.column_stack([X.ravel(), Y.ravel(), heights(X).ravel()])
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
    """A rigid textured plate and an xyz gantry: x, y PD-actuated, z free (the pin's weight loads
    it). The pin tip is a compliant hydroelastic sphere (modulus 1e7 Pa, as sdf/hand.sdf)."""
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


def stroke(tmp_path, name, heights, *, speed=0.1, dt=2e-4, rate=5000.0, duration=0.4,
           settle=0.05, pin_radius=0.001, pin_mass=0.05, robot_noise=None):
    """Drag the pin across the plate at constant speed; return (t, signal, force (3, n))."""
    # the plate spans the stroke plus 5 mm at each end
    plate = ridge_plate(tmp_path / f"{name}.obj", heights, length=speed * duration + 0.01)
    sdf_path = tmp_path / f"{name}.sdf"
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
    knots = np.array([[x0, x0, x0 + speed * duration], [0, 0, 0], [0, speed, speed], [0, 0, 0]])
    source = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.FirstOrderHold([0.0, settle, settle + duration], knots)))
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
                       [x0, 0.0, pin_radius + float(np.max(heights(np.array([0.0]))))])
    sim.AdvanceTo(settle + duration)
    t = signal_log.FindLog(root).sample_times()
    return t, signal_log.FindLog(root).data()[0], force_log.FindLog(root).data()


def ridges(period, amplitude=3e-5):
    """Height field z(x) of sinusoidal ridges along y (period and amplitude in m)."""
    return lambda x: amplitude * np.cos(2 * np.pi * x / period)


TEXTURES = {
    "ridges 2 mm": (ridges(0.002), 0.002),
    "ridges 4 mm": (ridges(0.004), 0.004),
    "two-scale 3 + 7.5 mm": (lambda x: ridges(0.003, 2e-5)(x) + ridges(0.0075, 2e-5)(x), None),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="dt = 2e-4 s, 5 kHz, 0.3 s strokes")
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    args = parser.parse_args()
    out = args.output_dir
    dt, rate, duration = (2e-4, 5000.0, 0.3) if args.quick else (1e-4, 10000.0, 0.6)
    speed = 0.1
    settle = 0.05
    noise = RobotNoise(hum_fundamental_hz=170.0, hum_amplitudes=(0.005, 0.002), seed=1)
    rows, spectra, traces = [], {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, (heights, period) in tqdm(TEXTURES.items(), desc="strokes"):
            for with_noise in (False, True):
                t0 = time.perf_counter()
                t, y, F = stroke(Path(tmp), f"plate{len(rows)}", heights, speed=speed, dt=dt,
                                 rate=rate, duration=duration, settle=settle,
                                 robot_noise=noise if with_noise else None)
                wall = time.perf_counter() - t0
                f, S = spectrum(t, y, t_start=settle + 0.05)
                peak = spectral_peak(f, S, fmax=150.0 if with_noise else 1000.0)
                key = label + (" + robot noise" if with_noise else "")
                spectra[key] = S
                traces[key] = (t, y)
                rows.append({
                    "texture": key,
                    "expected_hz": None if period is None else speed / period,
                    "peak_hz": float(peak),
                    "error_pct": None if period is None else 100 * (peak / (speed / period) - 1),
                    "signal_rms": float(np.std(y[t > settle + 0.05])),
                    "mean_normal_force_N": float(np.mean(F[2][t > settle + 0.05])),
                    "wall_s": wall,
                    "wall_per_sim_s": wall / (settle + duration),
                })
    keys = list(spectra)
    corr = np.array([[spectral_correlation(f, spectra[a], spectra[b]) for b in keys] for a in keys])
    clean = [k for k in keys if "noise" not in k]
    max_corr_clean = max(corr[keys.index(a), keys.index(b)]
                         for i, a in enumerate(clean) for b in clean[i + 1:])

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for k in clean:
        t, y = traces[k]
        m = (t > settle + 0.1) & (t < settle + 0.25)
        axes[0].plot(t[m], y[m], lw=0.8, label=k)
        axes[1].semilogy(f[f < 500], spectra[k][f < 500] + 1e-9, lw=0.8, label=k)
    axes[0].set(xlabel="time (s)", ylabel="sensor signal (N-equivalent)", title="signal")
    axes[1].set(xlabel="frequency (Hz)", ylabel="|FFT| (Hann)", title=f"spectra, v = {speed} m/s")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "vibration_spectra.png", dpi=110)

    command = "python benchmarks/vibration_spectra.py" + (" --quick" if args.quick else "")
    data = {"command": command, "dt": dt, "rate_hz": rate, "speed": speed, "duration": duration,
            "rows": rows, "correlation_keys": keys, "correlation": corr.tolist(),
            "max_correlation_between_clean_textures": float(max_corr_clean),
            "load_average_1min": os.getloadavg()[0]}
    (out / "vibration_spectra.json").write_text(json.dumps(data, indent=2))
    lines = [
        "# Vibration sensor: spectra of stroked textures",
        "",
        f"Command: `{command}` (plant dt = {dt} s, SAP hydroelastic, sensor {rate:.0f} Hz, "
        f"{duration} s strokes at {speed} m/s after {settle} s settling; load average "
        f"{data['load_average_1min']:.1f}).",
        "",
        "| texture | expected v/p (Hz) | spectral peak (Hz) | error | signal rms | mean Fz (N) "
        "| wall s per simulated s (incl. plate mesh + build) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        exp = "-" if r["expected_hz"] is None else f"{r['expected_hz']:.1f}"
        err = "-" if r["error_pct"] is None else f"{r['error_pct']:+.2f} %"
        lines.append(f"| {r['texture']} | {exp} | {r['peak_hz']:.2f} | {err} | "
                     f"{r['signal_rms']:.4f} | {r['mean_normal_force_N']:.3f} | "
                     f"{r['wall_per_sim_s']:.2f} |")
    lines += ["", f"Largest correlation between different noise-free textures: "
              f"{max_corr_clean:.2f} (target: < 0.8). With robot noise the peak search is "
              "limited to <= 150 Hz (the 170 Hz hum is the strongest line above).",
              "", "![spectra](vibration_spectra.png)", "", "## Details", "",
              "Spectral correlation (magnitude spectra 0-500 Hz):", "",
              "| | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for i, k in enumerate(keys):
        lines.append(f"| {k} | " + " | ".join(f"{c:.2f}" for c in corr[i]) + " |")
    (out / "vibration_spectra.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
