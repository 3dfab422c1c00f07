"""Output writers of a run: records of a model taken on a schedule, kept apart from its state.

A writer belongs to the run, not to the model: the model says what it is now (fields,
diagnostics), the writer decides when to take a record and where the records go. With a
folder, every record is also appended to a file of fixed-size float64 rows there, so a
checkpoint holds the model's state and each writer's record count only (it does not grow
with the run), and a resumed run finds its records on disk and cuts off any written after
the checkpoint it resumed from.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np


class RecordWriter:
    """Takes ``record(model)`` (a flat float array of fixed length) whenever the model clock has
    advanced by ``interval`` [s] since the last record (the first step always records), or
    whenever ``due(model)`` says so.

    Parameters
    ----------
    name : str
        Names the records (and their file ``<name>.f64`` in ``folder``).
    record : callable
        ``record(model) -> 1D float array``; its first entry must be the model time [s].
    interval : float, optional
        Simulated time between records [s]. A record is due once
        ``time >= last + interval (1 - 1e-9)`` (the relative slack absorbs round-off in sums
        of time steps).
    due : callable, optional
        ``due(model) -> bool`` instead of ``interval``: for a model whose records fall on
        steps of its own choosing.
    folder : path, optional
        Where the records are mirrored; None keeps them in memory only.
    """

    def __init__(self, name: str, record: Callable, interval: float | None = None, folder: str | Path | None = None,
                 due: Callable | None = None):
        if (interval is None) == (due is None):
            raise ValueError(f"writer {name}: give interval or due, not both or neither")
        self.name = name
        self.record = record
        self.interval = None if interval is None else float(interval)
        self._due = due
        self.path = None if folder is None else Path(folder) / f"{name}.f64"
        self.rows: list[np.ndarray] = []
        self._fh = None
        self._continues = False   # True once load_state has taken records from the file

    # -- schedule
    def due(self, model) -> bool:
        if self._due is not None:
            return bool(self._due(model))
        return not self.rows or model.time >= self.rows[-1][0] + self.interval * (1 - 1e-9)

    def write(self, model) -> None:
        row = np.ascontiguousarray(self.record(model), dtype=np.float64)
        if self.rows and row.size != self.rows[0].size:
            raise ValueError(f"writer {self.name}: record of {row.size} values, expected {self.rows[0].size}")
        self.rows.append(row)
        if self.path is not None:
            if self._fh is None:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                # a run that did not resume starts its file afresh: records left by a run that
                # was killed before its first checkpoint are not this run's
                self._fh = open(self.path, "ab" if self._continues else "wb")
                self._continues = True
            self._fh.write(row.tobytes())

    # -- results
    def array(self, width: int | None = None) -> np.ndarray:
        """The records as an (n, width) array."""
        if not self.rows:
            return np.zeros((0, width or 0))
        return np.vstack(self.rows)

    # -- checkpoints
    def flush(self) -> None:
        if self._fh is not None:
            self._fh.flush()

    def state(self) -> dict:
        """What a checkpoint keeps of this writer: the number of records (and their width)."""
        self.flush()
        width = self.rows[0].size if self.rows else 0
        return {f"writer_{self.name}_count": np.int64(len(self.rows)), f"writer_{self.name}_width": np.int64(width)}

    def load_state(self, state: dict) -> None:
        """Take back the records a checkpoint counted from this writer's file; cut off the rest."""
        count = int(state[f"writer_{self.name}_count"])
        width = int(state[f"writer_{self.name}_width"])
        self.close()
        self.rows = []
        self._continues = True
        if count == 0:
            if self.path is not None and self.path.exists():
                self.path.unlink()
            return
        if self.path is None or not self.path.exists():
            raise FileNotFoundError(f"writer {self.name}: the checkpoint counts {count} records but {self.path} is missing")
        data = np.fromfile(self.path, dtype=np.float64)
        if data.size < count * width:
            raise ValueError(f"writer {self.name}: {self.path} holds {data.size // max(width, 1)} records, "
                             f"the checkpoint counts {count}")
        data = data[: count * width].reshape(count, width)
        self.rows = [row.copy() for row in data]
        with open(self.path, "r+b") as fh:   # records written after the checkpoint are not part of this run
            fh.truncate(count * width * 8)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class AccumulatorWriter:
    """Feeds ``sample(accumulator, model)`` into an accumulator (a time average, e.g. the DEM's
    ``ProfileAccumulator``) whenever ``due(model)``. Its state, the accumulator's sums, is of
    fixed size and goes into every checkpoint."""

    def __init__(self, name: str, accumulator, sample: Callable, due: Callable):
        self.name = name
        self.accumulator = accumulator
        self.sample = sample
        self._due = due

    def due(self, model) -> bool:
        return bool(self._due(model))

    def write(self, model) -> None:
        self.sample(self.accumulator, model)

    def flush(self) -> None:
        pass

    def state(self) -> dict:
        return {f"writer_{self.name}_{k}": v for k, v in self.accumulator.state_dict().items()}

    def load_state(self, state: dict) -> None:
        prefix = f"writer_{self.name}_"
        self.accumulator.load_state_dict({k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)})
