"""The table of a sweep's runs: ``runs.csv`` appended row by row as runs finish (an
interrupted sweep keeps every finished row), ``runs.parquet`` (pyarrow) written from it
in run order when the sweep ends or stops.

Columns: ``run``, one per swept parameter (``<instance>.<parameter>``), ``status``
(ok | diverged | failed), ``error``, the metrics of :data:`~ckc_fmu.sweep.worker.METRICS`,
``steps``, ``wall_time_s``, ``worker``. Floats are written with ``repr`` (shortest text
that reads back to the same double), so a resumed sweep compares swept values exactly.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Iterable, Optional

from ..core.errors import InputError
from .spec import Sweep
from .worker import METRICS

TAIL = ("status", "error") + METRICS + ("steps", "wall_time_s", "worker")


def columns(sweep: Sweep) -> tuple[str, ...]:
    return ("run",) + sweep.keys + TAIL


def _text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def _same(text: str, value) -> bool:
    if isinstance(value, bool):
        return text == _text(value)
    if isinstance(value, float):
        try:
            return float(text) == value or (math.isnan(value) and math.isnan(float(text)))
        except ValueError:
            return False
    return text == str(value)


class RunTable:
    """runs.csv of one sweep in ``out``; ``resume`` keeps the rows already there (they must
    belong to the same runs), otherwise the table starts empty."""

    def __init__(self, out: Path, sweep: Sweep, resume: bool) -> None:
        self.sweep = sweep
        self.csv = out / "runs.csv"
        self.parquet = out / "runs.parquet"
        self.columns = columns(sweep)
        self.rows: dict[int, dict] = self._read() if resume and self.csv.is_file() else {}
        if not self.rows:
            with open(self.csv, "w", newline="", encoding="utf-8") as f:
                csv.writer(f).writerow(self.columns)

    def _read(self) -> dict[int, dict]:
        with open(self.csv, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            if tuple(reader.fieldnames or ()) != self.columns:
                raise InputError(f"--resume: {self.csv} has columns {reader.fieldnames}, not those of sweep "
                                 f"{self.sweep.name!r}; use another --out or run without --resume")
            rows = {}
            for line in reader:
                run = int(line["run"])
                if run >= len(self.sweep.runs) or not all(
                        _same(line[k], v) for k, v in self.sweep.runs[run]):
                    raise InputError(f"--resume: {self.csv} row of run {run} does not match the sweep file's "
                                     f"run {run} (the sweep changed); use another --out or run without --resume")
                rows[run] = _typed(line)
        return rows

    @property
    def done(self) -> set[int]:
        return set(self.rows)

    def append(self, row: dict) -> None:
        """Add a finished run (written and flushed at once)."""
        values = dict(self.sweep.runs[row["run"]])
        full = {**{k: values[k] for k in self.sweep.keys}, **row}
        with open(self.csv, "a", newline="", encoding="utf-8") as f:
            csv.writer(f).writerow([_text(full[c]) for c in self.columns])
        self.rows[row["run"]] = full

    def sorted_rows(self) -> list[dict]:
        return [self.rows[k] for k in sorted(self.rows)]

    def write_parquet(self) -> Path:
        """runs.parquet in run order, one typed column per field."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = self.sorted_rows()
        table = pa.table({c: [r.get(c) for r in rows] for c in self.columns}) if rows else \
            pa.table({c: pa.array([], pa.string()) for c in self.columns})
        pq.write_table(table, self.parquet)
        return self.parquet

    def counts(self) -> dict[str, int]:
        out = {"ok": 0, "diverged": 0, "failed": 0}
        for r in self.rows.values():
            out[r["status"]] = out.get(r["status"], 0) + 1
        return out


def _typed(line: dict) -> dict:
    """A csv row back to Python values (numbers where the text is one)."""
    out = {}
    for k, v in line.items():
        if k in ("status", "error", "worker"):
            out[k] = v
        elif k in ("run", "steps"):
            out[k] = int(v)
        else:
            out[k] = _number(v)
    return out


def _number(text: str):
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read(path: Path) -> list[dict]:
    """The rows of a runs.csv as typed dicts (for plots and tests)."""
    with open(path, newline="", encoding="utf-8") as f:
        return [_typed(r) for r in csv.DictReader(f)]


def best(rows: Iterable[dict], metric: str = "max_path_deviation_mm") -> Optional[dict]:
    ok = [r for r in rows if r["status"] == "ok" and isinstance(r.get(metric), float) and math.isfinite(r[metric])]
    return min(ok, key=lambda r: r[metric]) if ok else None
