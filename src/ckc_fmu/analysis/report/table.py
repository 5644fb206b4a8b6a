"""The rows of the report-versus-ours table, and their two renderings (Markdown, JSON).

A :class:`Published` is one number as the report prints it, with the one-line reason for
the difference and the docs section that argues it; a :class:`Row` adds our value, what
produced it and whether ``--quick`` shortened that run. Units are the report's (mm, %,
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
class Row:
    """A published number beside ours. ours: the value (None: not a number), ours_text: as
    printed, source: the computation or run that gave it, shortened: ``--quick`` cut that run."""

    published: Published
    ours: Optional[float]
    ours_text: str
    source: str
    shortened: bool = False

    @property
    def difference(self) -> Optional[float]:
        a, b = self.published.report_value, self.ours
        if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
            return None
        return b - a

    def difference_text(self) -> str:
        d = self.difference
        if d is None:
            return "—"
        unit = " points" if self.published.unit == "%" else (f" {self.published.unit}" if self.published.unit else "")
        return f"{d:+.3g}{unit}"

    def as_dict(self) -> dict:
        p = asdict(self.published)
        p.update(ours=_finite(self.ours), ours_text=self.ours_text, difference=self.difference,
                 source=self.source, shortened=self.shortened)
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
    mark = " (shortened by --quick)" if r.shortened else ""
    return (f"| {p.quantity} | {p.report} | {r.ours_text}{mark} | {r.difference_text()} | "
            f"{p.reason} ([why]({p.link})) |")


def as_json(rows: Iterable[Row], quick: bool) -> dict:
    """The table as one JSON-ready object: ``{"quick": bool, "rows": [...]}``."""
    return {"quick": bool(quick), "rows": [r.as_dict() for r in rows]}


def slug(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading (lower case, punctuation dropped, spaces to '-')."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")
