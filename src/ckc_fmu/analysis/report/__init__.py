"""Every number of the report beside ours, with the reason for each difference
(``ckc-fmu reproduce``).

========================  ===============================================================
module                    holds
========================  ===============================================================
:mod:`.published`         the report's numbers as printed, reasons, links to the argument
:mod:`.analytic`          our values without a run (linearization, design, force offsets)
:mod:`.runs`              the runs (``ckc-fmu run`` as a user types it), read back
:mod:`.measured`          our simulation and experiment values from those runs
:mod:`.table`             rows, Markdown and JSON
========================  ===============================================================
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from .analytic import design_values, force_offset_values
from .measured import measured_values
from .published import PUBLISHED
from .runs import full_stop, run_all, specs
from .table import Row, Shortened, as_json, markdown

__all__ = ["reproduce", "rows_of", "write", "markdown", "as_json", "Row", "Shortened", "PUBLISHED"]


def rows_of(runs: dict, quick: bool) -> list[Row]:
    """The table's rows, in PUBLISHED order, from the run folders (by run name); a row of a
    run that ``--quick`` shortened is marked with the run's stop and the full one."""
    shortened = {s.name: Shortened(float(runs[s.name].info["stop_s"]), full_stop(s))
                 for s in specs() if quick and s.quick_stop is not None}
    values = {k: (*v, None) for k, v in {**design_values(), **force_offset_values()}.items()}
    values.update(measured_values(runs))
    rows = []
    for p in PUBLISHED:
        value, text, source, run = values[p.key]
        rows.append(Row(p, value, text, source, shortened=shortened.get(run), run=run))
    return rows


def write(rows: list[Row], out: Path, quick: bool) -> tuple[Path, Path]:
    """out/report_table.md and out/report_table.json."""
    md, js = out / "report_table.md", out / "report_table.json"
    md.write_text(markdown(rows), encoding="utf-8")
    js.write_text(json.dumps(as_json(rows, quick), indent=1, ensure_ascii=False, allow_nan=False) + "\n",
                  encoding="utf-8")
    return md, js


def reproduce(out: Path, quick: bool = False, progress: Callable[[str], None] = lambda s: None) -> list[Row]:
    """Run everything into out/runs/, write the two tables into out/; the rows."""
    runs = run_all(Path(out) / "runs", quick, progress)
    rows = rows_of(runs, quick)
    write(rows, Path(out), quick)
    return rows
