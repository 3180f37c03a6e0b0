"""Robot, table, object and textured-surface models (SDFormat) for the simulated station.

Files shipped in this package (``arm.sdf``, ``hand.sdf``, ``table.sdf``) are found with
:func:`model_path`; generated models (boxes, textured surface plates) are written by
:mod:`sdf.objects` and :mod:`sdf.surfaces` into :func:`cache_dir`, never into git.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir", "model_path", "MODEL_DIR"]

#: The directory holding the SDFormat files shipped with the package.
MODEL_DIR: Path = Path(__file__).resolve().parent

_REPO_ROOT: Path = MODEL_DIR.parent


def model_path(name: str) -> Path:
    """Return the path of a model file shipped in ``sdf/``.

    Parameters
    ----------
    name : str
        File name, e.g. ``"arm.sdf"``; ``".sdf"`` is appended when it has no suffix
        (``model_path("hand")`` is ``sdf/hand.sdf``).

    Returns
    -------
    pathlib.Path
        Absolute path of the existing file.

    Raises
    ------
    ValueError
        If ``name`` is not a non-empty string or path.
    FileNotFoundError
        If no such file is shipped; the message names the file and lists what exists.
    """
    if not isinstance(name, (str, os.PathLike)) or not str(name):
        raise ValueError(f"model_path: name must be a non-empty file name, got {name!r}")
    rel = Path(name)
    if rel.suffix == "":
        rel = rel.with_suffix(".sdf")
    path = (MODEL_DIR / rel).resolve()
    if not path.is_file():
        shipped = sorted(p.name for p in MODEL_DIR.glob("*.sdf"))
        raise FileNotFoundError(
            f"model file {str(rel)!r} not found in {MODEL_DIR} (shipped models: {shipped})"
        )
    return path


def cache_dir() -> Path:
    """Return (and create) the directory for generated model files.

    It is ``$MULTIPHASE_CACHE`` when that environment variable is set, else
    ``<repo>/.cache/models`` (git-ignored).
    """
    env = os.environ.get("MULTIPHASE_CACHE")
    path = Path(env).expanduser() if env else _REPO_ROOT / ".cache" / "models"
    path.mkdir(parents=True, exist_ok=True)
    return path
