"""Checkpoints: a model's state as a compressed .npz with JSON metadata, written atomically."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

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
    """Read a checkpoint written by ``save_checkpoint``: (state, meta)."""
    with np.load(Path(path), allow_pickle=False) as data:
        state = {k: data[k].copy() for k in data.files if k != _META_KEY}
        meta = json.loads(bytes(data[_META_KEY]).decode())
    for k, v in state.items():
        if v.ndim == 0:
            state[k] = v[()]
    return state, meta
