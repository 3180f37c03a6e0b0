"""Vibration-sensor spectra of a compliant pin stroking textured plates (systems.tactile).

A 1 mm-radius compliant hydroelastic pin (1e7 Pa, 50 g load) on an xyz gantry is dragged at constant
speed over rigid trimesh plates (ridges of 2 mm and 4 mm period, 30 um amplitude, and a two-scale
texture of 3 mm + 7.5 mm ridges); the pin's contact force goes through the sensor model (pin
resonance 1 kHz, membrane 3 kHz, 20 Hz high-pass). Reported: the spectral peak against ``v / p``,
the spectral correlation between textures (magnitude spectra 0-500 Hz, Pearson), and the wall
time per simulated second. The gantry rig is ``diagrams.tactile.gantry_stroke``, as in the
vibration-sensor tests.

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
from tqdm import tqdm  # noqa: E402

import diagrams.station  # noqa: E402, F401  (pydrake import order)
from diagrams.tactile import gantry_stroke, sinusoidal_ridges  # noqa: E402
from models.tactile import magnitude_spectrum, spectral_correlation, spectral_peak  # noqa: E402
from systems.tactile import RobotNoise  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


TEXTURES = {
    "ridges 2 mm": (sinusoidal_ridges(0.002), 0.002),
    "ridges 4 mm": (sinusoidal_ridges(0.004), 0.004),
    "two-scale 3 + 7.5 mm": (lambda x: sinusoidal_ridges(0.003, 2e-5)(x)
                             + sinusoidal_ridges(0.0075, 2e-5)(x), None),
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
                t, y, F = gantry_stroke(Path(tmp), f"plate{len(rows)}", heights, speed=speed, dt=dt,
                                 rate=rate, duration=duration, settle=settle,
                                 robot_noise=noise if with_noise else None)
                wall = time.perf_counter() - t0
                f, S = magnitude_spectrum(t, y, t_start=settle + 0.05)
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
