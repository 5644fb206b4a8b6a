"""The table of a sweep's runs: ``runs.csv`` appended row by row as runs finish (an
interrupted sweep keeps every finished row), ``runs.parquet`` (pyarrow) written from it
in run order when the sweep ends or stops, and ``sweep.json``, the sweep's definition
(:meth:`~.spec.Sweep.definition`), beside them.

Columns: ``run``, one per swept parameter (``<instance>.<parameter>``), the experiment
(``stop``, ``step`` [s], ``algorithm``, ``fmi``), ``digest`` (:mod:`.identity`),
``status`` (ok | diverged | failed), ``error``, the metrics of
:data:`~ckc_fmu.sweep.worker.METRICS`, ``steps``, ``wall_time_s``, ``worker``. Floats are
written with ``repr`` (shortest text that reads back to the same double), so a resumed
sweep compares swept values exactly.

Writes: runs.csv is created (and, on ``--resume``, rewritten with the rows kept),
runs.parquet and sweep.json are written, each as a temporary file renamed over the old
one, so a kill leaves the old file or the new one; a row is appended with one ``write``
call. A last row cut short all the same (power lost mid-write) is dropped by ``--resume``
and its run runs again.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Iterable, Optional

from ..core.errors import InputError
from . import identity
from .spec import Sweep
from .worker import METRICS, STATUSES

TAIL = ("status", "error") + METRICS + ("steps", "wall_time_s", "worker")
#: what a row ran: the experiment and the digest of everything that determines it
IDENTITY = identity.EXPERIMENT + ("digest",)
_TEXT = ("status", "error", "worker", "algorithm", "fmi", "digest")
_FLOATS = ("stop", "step") + METRICS + ("wall_time_s",)
_AFRESH = "use another --out, or run without --resume to start it afresh"


def columns(sweep: Sweep) -> tuple[str, ...]:
    return ("run",) + sweep.keys + IDENTITY + TAIL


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


def _line(fields: list[str]) -> bytes:
    """One csv record (quoted as csv.writer quotes, ending in \\r\\n) as UTF-8 bytes."""
    buf = io.StringIO(newline="")
    csv.writer(buf).writerow(fields)
    return buf.getvalue().encode("utf-8", errors="backslashreplace")


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``path`` as a temporary file beside it renamed over it: the old file or the new, never half."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _append(path: Path, data: bytes) -> None:
    """Append ``data`` with one write call (a loop only if the system writes less)."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    finally:
        os.close(fd)


class _Bad(Exception):
    """A csv record that is not a row of this sweep (the reason is the message)."""


class RunTable:
    """runs.csv of one sweep in ``out``; ``resume`` keeps the rows already there that this
    sweep would make (same digest), after checking that ``out`` holds this sweep's
    definition (InputError naming what differs otherwise); without it the table starts empty.
    ``notes``: what resuming dropped, one line each, for the command to print."""

    def __init__(self, out: Path, sweep: Sweep, resume: bool) -> None:
        self.sweep = sweep
        self.out = Path(out)
        self.csv = self.out / "runs.csv"
        self.parquet = self.out / "runs.parquet"
        self.json = self.out / "sweep.json"
        self.columns = columns(sweep)
        self.notes: list[str] = []
        self.rows: dict[int, dict] = {}
        fields: dict[int, list[str]] = {}
        if resume and self.csv.is_file():
            recorded = self._recorded()
            fields = self._read(recorded)
        self.parquet.unlink(missing_ok=True)  # written again from these rows; never one of other rows
        write_atomic(self.json, (json.dumps(sweep.definition(), indent=1) + "\n").encode("utf-8"))
        write_atomic(self.csv, b"".join(_line(f) for f in [list(self.columns)] + list(fields.values())))

    # -- resuming ---------------------------------------------------------------------------

    def _recorded(self) -> dict:
        """sweep.json of ``out``, checked to hold this sweep's definition."""
        if not self.json.is_file():
            raise InputError(f"--resume: {self.csv} has no {self.json.name} beside it (written by an older "
                             f"ckc-fmu, or not by a sweep), so what its rows ran is unknown; {_AFRESH}")
        try:
            recorded = json.loads(self.json.read_text(encoding="utf-8"))
            if not isinstance(recorded, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as exc:
            raise InputError(f"--resume: {self.json}: not a sweep definition ({exc}); {_AFRESH}") from None
        diffs = identity.differences(self.sweep.definition(), recorded, str(self.json))
        if diffs:
            raise InputError(f"--resume: {self.out} holds another sweep: {'; '.join(diffs)}; {_AFRESH}")
        return recorded

    def _read(self, recorded: dict) -> dict[int, list[str]]:
        """The rows of runs.csv this sweep would make (their fields by run id, in file order);
        fills rows and notes. A damaged last row is dropped (its run runs again), a damaged
        row before it is an InputError naming the line."""
        text = self.csv.read_bytes().decode("utf-8", errors="surrogateescape")
        records = self._records(text)
        if not records:
            return {}
        header = records.pop(0)[1]
        if tuple(header) != self.columns:
            raise InputError(f"--resume: {self.csv} has columns {header}, not those of sweep "
                             f"{self.sweep.name!r} {list(self.columns)}; {_AFRESH}")
        kept: dict[int, list[str]] = {}
        stale = 0
        for i, (line, f) in enumerate(records):
            last = i == len(records) - 1
            try:
                if last and not text.endswith("\n"):
                    raise _Bad("no line end (its write was cut short)")
                run, row = self._parse(f)
            except _Bad as bad:
                if not last:
                    raise InputError(f"--resume: {self.csv}: line {line}: {bad}: the file is damaged there; delete "
                                     f"that line (its run runs again), or {_AFRESH}") from None
                self.notes.append(f"{self.csv}: line {line} (the last row): {bad}: dropped, its run runs again")
                continue
            if row["digest"] != self.sweep.digest(run) or not self._matches(run, f):
                stale += 1
                continue
            kept.pop(run, None)
            kept[run], self.rows[run] = f, row
        if stale:
            self.notes.append(f"{self.csv}: {stale} row(s) ran other content ({self._what_changed(recorded)}): "
                              "they run again")
        return kept

    def _records(self, text: str) -> list[tuple[int, list[str]]]:
        """(first line number, fields) of every csv record; a record the csv reader cannot
        read is an InputError naming its line, or, as the last one, dropped."""
        reader = csv.reader(io.StringIO(text, newline=""))
        out, start = [], 1
        try:
            for fields in reader:
                out.append((start, fields))
                start = reader.line_num + 1
        except csv.Error as exc:
            if reader.line_num < sum(1 for _ in io.StringIO(text, newline="")):  # lines follow it
                raise InputError(f"--resume: {self.csv}: line {start}: not a csv row ({exc}): the file is damaged "
                                 f"there; delete that line (its run runs again), or {_AFRESH}") from None
            self.notes.append(f"{self.csv}: line {start} (the last row): not a csv row ({exc}): dropped, "
                              "its run runs again")
        return out

    def _parse(self, f: list[str]) -> tuple[int, dict]:
        """(run id, typed row) of a record, or _Bad saying why it is not a row."""
        if len(f) != len(self.columns):
            raise _Bad(f"{len(f)} field(s), not the {len(self.columns)} columns of this sweep")
        if any("\x00" in v or any("\udc80" <= ch <= "\udcff" for ch in v) for v in f):
            raise _Bad("bytes that are not UTF-8 text")
        row = dict(zip(self.columns, f))
        try:
            run, steps = int(row["run"]), int(row["steps"])
            for k in _FLOATS:
                float(row[k])
        except ValueError as exc:
            raise _Bad(f"a number does not read ({exc})") from None
        if not 0 <= run < len(self.sweep.runs) or steps < 0:
            raise _Bad(f"run {row['run']} is not a run of this sweep (0 .. {len(self.sweep.runs) - 1})")
        if row["status"] not in STATUSES:
            raise _Bad(f"status {row['status']!r} is not one of {', '.join(STATUSES)}")
        if len(row["digest"]) != 16 or any(c not in "0123456789abcdef" for c in row["digest"]):
            raise _Bad(f"digest {row['digest']!r} is not 16 hex digits")
        return run, _typed(row)

    def _matches(self, run: int, f: list[str]) -> bool:
        """The record's swept values and experiment are those of this sweep's run."""
        row = dict(zip(self.columns, f))
        expected = list(self.sweep.runs[run]) + list(self.sweep.experiment)
        return all(_same(row[k], v) for k, v in expected)

    def _what_changed(self, recorded: dict) -> str:
        """What differs between this sweep's base and the one sweep.json recorded, in words."""
        here = self.sweep.definition()
        fmus = recorded.get("fmus") if isinstance(recorded.get("fmus"), dict) else {}
        changed = [f"the FMU of {k} changed" for k, v in here["fmus"].items() if v != fmus.get(k)]
        if here["ckc_fmu"] != recorded.get("ckc_fmu"):
            changed.append(f"ckc-fmu {here['ckc_fmu']} here, {recorded.get('ckc_fmu')} in {self.json.name}")
        if not changed and here["base"] != recorded.get("base"):
            changed = [f"the base scenario {self.sweep.scenario_file.name} changed"]
        return ", ".join(changed) or "digest differs"

    # -- recording --------------------------------------------------------------------------

    @property
    def done(self) -> set[int]:
        return set(self.rows)

    def append(self, row: dict) -> None:
        """Add a finished run (written at once, with its experiment and digest)."""
        run = row["run"]
        full = {**dict(self.sweep.runs[run]), **dict(self.sweep.experiment), "digest": self.sweep.digest(run), **row}
        line = _line([_text(full[c]) for c in self.columns])
        # the row in memory first: a Ctrl-C that lands while the line is written is handled after
        # the write returns, so runs.parquet and the "kept" count hold every row runs.csv has
        self.rows[run] = {c: full[c] for c in self.columns}
        _append(self.csv, line)

    def sorted_rows(self) -> list[dict]:
        return [self.rows[k] for k in sorted(self.rows)]

    def write_parquet(self) -> Path:
        """runs.parquet in run order, one typed column per field (written atomically)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = self.sorted_rows()
        table = pa.table({c: [r.get(c) for r in rows] for c in self.columns}) if rows else \
            pa.table({c: pa.array([], pa.string()) for c in self.columns})
        buf = pa.BufferOutputStream()
        pq.write_table(table, buf)
        write_atomic(self.parquet, buf.getvalue().to_pybytes())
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
        if k in _TEXT:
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
