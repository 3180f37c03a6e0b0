"""A figure of the textured surface materials: height maps and a stroke-line profile each.

Run ``python -m sdf.gallery [out.png]`` (default ``<cache>/surface_gallery.png``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sdf import cache_dir  # noqa: E402
from sdf.surfaces import MATERIALS, SurfaceSpec, height_field, surface_grid  # noqa: E402

__all__ = ["plot_materials"]


def plot_materials(
    path: str | Path,
    materials: dict[str, SurfaceSpec] | None = None,
    size=(0.03, 0.015),
    resolution: float = 1e-4,
) -> Path:
    """Save a grid of height maps (mm) with the profile along the plate's centre line.

    Parameters
    ----------
    path : str or Path
        The PNG to write.
    materials : dict of str to SurfaceSpec, optional
        Default :data:`sdf.surfaces.MATERIALS`.
    size : array_like, shape (2,)
        Plotted extent (Lx, Ly), m.
    resolution : float
        Grid spacing, m.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    materials = MATERIALS if materials is None else materials
    if not materials:
        raise ValueError("materials must hold at least one SurfaceSpec")
    x, y = surface_grid(size, resolution)
    n = len(materials)
    fig, axes = plt.subplots(n, 2, figsize=(10, 1.6 * n), squeeze=False,
                             gridspec_kw={"width_ratios": [2, 3]})
    for row, (name, spec) in enumerate(materials.items()):
        h = height_field(spec, x, y) * 1e3
        ax_map, ax_line = axes[row]
        ax_map.imshow(h, extent=[x.min() * 1e3, x.max() * 1e3, y.min() * 1e3, y.max() * 1e3],
                      origin="lower", cmap="gray", aspect="equal")
        ax_map.set_title(f"{name} ({spec.kind})", fontsize=8)
        ax_map.tick_params(labelsize=6)
        ax_line.plot(x[0] * 1e3, h[h.shape[0] // 2], lw=0.8)
        ax_line.set_ylabel("h [mm]", fontsize=7)
        ax_line.tick_params(labelsize=6)
        ax_line.set_ylim(min(-0.05, float(np.min(h)) * 1.1), 0.05)
    axes[-1, 0].set_xlabel("x [mm]", fontsize=7)
    axes[-1, 1].set_xlabel("x [mm] (stroke along the centre line)", fontsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", nargs="?", default=str(cache_dir() / "surface_gallery.png"))
    args = parser.parse_args(argv)
    print(plot_materials(args.out))


if __name__ == "__main__":
    main()
