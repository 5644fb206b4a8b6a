"""What a run records: the :class:`Observer` filling a preallocated array, the :class:`Result`."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np


@dataclass
class Result:
    """What a run recorded.

    columns : ('time', 'inst.var', ...); data : (rows, columns) ndarray, SI units;
    completed : the run reached the stop time; error : message of the failure (or None);
    steps : communication steps taken; wall_time : [s] of the stepping loop;
    timing : realtime statistics (None unless paced); log : FMU messages (instance, status, category, text).
    """

    columns: tuple[str, ...]
    data: np.ndarray
    completed: bool
    error: Optional[str] = None
    steps: int = 0
    wall_time: float = 0.0
    timing: Optional[dict] = None
    log: list = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.column(name)

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]


class Observer:
    """Records the value slots ``index`` at every ``every``-th communication point into a
    preallocated (rows, 1 + len(index)) array (no per-step allocation)."""

    def __init__(self, columns: Sequence[str], index: Sequence[int], every: int, steps: int) -> None:
        self.columns = ("time",) + tuple(columns)
        self.index = np.asarray(index, dtype=np.intp)
        self.every = int(every)
        self.rows = np.empty((self.rows_for(steps, self.every), 1 + len(index)))
        self.n = 0

    def observe(self, t: float, values: np.ndarray) -> np.ndarray:
        row = self.rows[self.n]
        row[0] = t
        values.take(self.index, out=row[1:])
        self.n += 1
        return row

    @staticmethod
    def rows_for(steps: int, every: int) -> int:
        """The rows preallocated for ``steps`` communication steps recorded every ``every``-th."""
        return steps // every + 2

    @property
    def data(self) -> np.ndarray:
        return self.rows[: self.n]
