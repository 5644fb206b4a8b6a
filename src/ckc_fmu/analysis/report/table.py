"""The rows of the report-versus-ours table, and their two renderings (Markdown, JSON).

A :class:`Published` is one number as the report prints it, with the one-line reason for
the difference and the docs section that argues it; a :class:`Row` adds our value, what
produced it and how ``--quick`` shortened that run (:class:`Shortened`; such a row is not
comparable: no difference, and the reason says so). Units are the report's (mm, %,
N/m, ...), never SI, because the table is read beside the report.
"""
from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass
from typing import Iterable, Optional, Sequence

#: the table's groups, in order: (key, title)
GROUPS: tuple[tuple[str, str], ...] = (
    ("design", "Linearization and controller design"),
    ("simulation", "Simulation (controller at 1 kHz, CkcPlant)"),
    ("experiment", "Experiment (controller at 3 samples/s, lab emulator)"),
)


@dataclass(frozen=True)
class Published:
    """One number of the report: key, group, quantity, the report's text and value
    (None: not a number, e.g. "stable"), unit, the reason for the difference and a link
    (``file#anchor``, relative to the repository root) to the section that argues it."""

    key: str
    group: str
    quantity: str
    report: str
    report_value: Optional[float]
    unit: str
    reason: str
    link: str


@dataclass(frozen=True)
class Shortened:
    """How ``--quick`` cut a run: its stop and the stop of the full run [s]."""

    stop_s: float
    full_stop_s: float


#: how a row of a shortened run shows its value (the value stays: it is what the run gave)
SHORTENED_MARK = " (shortened by --quick)"


@dataclass(frozen=True)
class Row:
    """A published number beside ours. ours: the value (None: not a number), ours_text: as
    printed, source: the computation or run that gave it, run: that run's name (None: no
    run), shortened: how ``--quick`` cut that run (None: full length).

    A row of a shortened run is not comparable: it shows its value, marked, but no
    difference and, for reason, that the run was shortened (e.g. a 16 s run of the 45 s
    circle fits only a part of the lap, so its value says nothing about the report's)."""

    published: Published
    ours: Optional[float]
    ours_text: str
    source: str
    shortened: Optional[Shortened] = None
    run: Optional[str] = None

    @property
    def comparable(self) -> bool:
        return self.shortened is None

    @property
    def difference(self) -> Optional[float]:
        a, b = self.published.report_value, self.ours
        if not self.comparable or a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
            return None
        return b - a

    @property
    def reason(self) -> str:
        """The published reason for the difference, or why there is no comparison."""
        if self.comparable:
            return self.published.reason
        s = self.shortened
        return (f"not comparable: the run ({self.run}) was shortened to {s.stop_s:g} s of {s.full_stop_s:g} s "
                f"by --quick; run without --quick to compare")

    def difference_text(self) -> str:
        d = self.difference
        if d is None:
            return "—"
        unit = " points" if self.published.unit == "%" else (f" {self.published.unit}" if self.published.unit else "")
        return f"{d:+.3g}{unit}"

    def as_dict(self) -> dict:
        p = asdict(self.published)
        p.update(ours=_finite(self.ours), ours_text=self.ours_text, difference=self.difference, reason=self.reason,
                 source=self.source, run=self.run, comparable=self.comparable,
                 shortened=None if self.shortened is None else asdict(self.shortened))
        return p


def _finite(v: Optional[float]) -> Optional[float]:
    return v if v is not None and math.isfinite(v) else None


def markdown(rows: Sequence[Row], group: Optional[str] = None) -> str:
    """The table (one group's rows, or all of them under one header per group) in Markdown."""
    head = ["| quantity | report | ours | difference | reason |", "|---|---|---|---|---|"]
    out = []
    for key, title in GROUPS:
        if group not in (None, key):
            continue
        body = [_line(r) for r in rows if r.published.group == key]
        if group is None:
            out += [f"### {title}", ""]
        out += head + body + [""]
    return "\n".join(out).rstrip("\n") + "\n"


def _line(r: Row) -> str:
    p = r.published
    if not r.comparable:
        return f"| {p.quantity} | {p.report} | {r.ours_text}{SHORTENED_MARK} | — | {r.reason} |"
    return (f"| {p.quantity} | {p.report} | {r.ours_text} | {r.difference_text()} | "
            f"{r.reason} ([why]({p.link})) |")


def as_json(rows: Iterable[Row], quick: bool) -> dict:
    """The table as one JSON-ready object: ``{"quick": bool, "rows": [...]}``."""
    return {"quick": bool(quick), "rows": [r.as_dict() for r in rows]}


def slug(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading (lower case, punctuation dropped, spaces to '-')."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")
