"""Checkpoints: a model's state as a compressed .npz with JSON metadata, written atomically."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from granflow.errors import InputError
from granflow.io.atomic import atomic_path

_META_KEY = "__meta__"


def save_checkpoint(path: str | Path, state: dict, meta: dict | None = None) -> Path:
    """Write ``state`` (name -> array or scalar) and ``meta`` (JSON-able) to ``path``."""
    arrays = {k: np.asarray(v) for k, v in state.items()}
    if _META_KEY in arrays:
        raise ValueError(f"state key {_META_KEY!r} is reserved")
    arrays[_META_KEY] = np.frombuffer(json.dumps(meta or {}).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return Path(path)


def load_checkpoint(path: str | Path) -> tuple[dict, dict]:
    """Read a checkpoint written by ``save_checkpoint``: (state, meta).

    Raises
    ------
    InputError
        If the file cannot be read or is not a whole granflow checkpoint (empty, truncated,
        garbled, another kind of file): one line naming it and what to do.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files") or _META_KEY not in data.files:
                raise ValueError("not a granflow checkpoint (no metadata)")
            state = {k: data[k].copy() for k in data.files if k != _META_KEY}
            meta = json.loads(bytes(data[_META_KEY]).decode())
        if not isinstance(meta, dict):
            raise ValueError("not a granflow checkpoint (metadata is not a table)")
    except Exception as exc:  # noqa: BLE001 - whatever the damage, one line (BadZipFile, EOFError, zlib...)
        text = (getattr(exc, "strerror", None) or str(exc) or type(exc).__name__).splitlines()[0]
        text = text if len(text) <= 80 else text[:77] + "..."
        raise InputError(f"checkpoint {str(path)!r}: cannot be read ({type(exc).__name__}: {text}); it is empty, "
                         "truncated or not a granflow checkpoint: remove it to start from the beginning") from None
    for k, v in state.items():
        if v.ndim == 0:
            state[k] = v[()]
    return state, meta
