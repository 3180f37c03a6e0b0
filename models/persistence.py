"""Save and load learned models as one ``.npz`` file holding arrays plus JSON metadata.

No pickle: arrays are stored natively and the metadata (model kind, schema version,
hyper-parameters) as a JSON string in the entry ``__metadata__``. Loading uses
``allow_pickle=False``, so a file can never execute code.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["save_model", "load_model"]

_META_KEY = "__metadata__"


def save_model(
    path: str | Path,
    kind: str,
    schema_version: int,
    arrays: dict[str, np.ndarray],
    metadata: dict[str, Any] | None = None,
) -> Path:
    """Write ``arrays`` and JSON ``metadata`` to ``path`` (``.npz`` appended if missing).

    Parameters
    ----------
    path : str or Path
        Destination file.
    kind : str
        Model kind, e.g. ``"STARHMM"``; checked on load.
    schema_version : int
        Version of the array layout; checked on load.
    arrays : dict of str to ndarray
        Numeric arrays (no object arrays).
    metadata : dict, optional
        JSON-serialisable hyper-parameters and fitted scalars.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        ``arrays`` holds the reserved key ``"__metadata__"`` or an object array.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from models.persistence import load_model, save_model
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = save_model(Path(tmp) / "demo", "Demo", 1, {"w": np.eye(2)}, {"q": 2})
    ...     arrays, meta = load_model(path, "Demo", 1)
    >>> path.name, arrays["w"].shape, meta
    ('demo.npz', (2, 2), {'kind': 'Demo', 'schema_version': 1, 'q': 2})
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz")
    if _META_KEY in arrays:
        raise ValueError(f"arrays must not contain the reserved key {_META_KEY!r}")
    meta = {"kind": kind, "schema_version": int(schema_version), **(metadata or {})}
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in payload.items():
        if v.dtype == object:
            raise ValueError(f"arrays[{k!r}] is an object array; store numbers or strings only")
    payload[_META_KEY] = np.array(json.dumps(meta))
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **payload)
    return path


def load_model(
    path: str | Path, kind: str, schema_version: int
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a file written by :func:`save_model`.

    Parameters
    ----------
    path : str or Path
        The file; ``.npz`` is appended when ``path`` itself does not exist.
    kind : str
        Expected model kind.
    schema_version : int
        Expected version of the array layout.

    Returns
    -------
    arrays : dict of str to ndarray
        Every stored array but the metadata.
    metadata : dict
        The JSON metadata, including ``kind`` and ``schema_version``.

    Raises
    ------
    ValueError
        If the file's kind or schema version does not match.
    FileNotFoundError
        If ``path`` does not exist.
    """
    path = Path(path)
    if not path.exists() and path.with_suffix(path.suffix + ".npz").exists():
        path = path.with_suffix(path.suffix + ".npz")
    with np.load(path, allow_pickle=False) as data:
        if _META_KEY not in data:
            raise ValueError(f"{path} has no {_META_KEY} entry: not written by save_model")
        meta = json.loads(str(data[_META_KEY]))
        arrays = {k: data[k] for k in data.files if k != _META_KEY}
    if meta.get("kind") != kind:
        raise ValueError(f"{path} holds a {meta.get('kind')!r} model, expected {kind!r}")
    if meta.get("schema_version") != schema_version:
        raise ValueError(
            f"{path} has schema version {meta.get('schema_version')}, "
            f"this code reads {schema_version}"
        )
    return arrays, meta
