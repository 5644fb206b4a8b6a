"""results.csv: the recorded communication points of a run, one file format for every verb."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence


def write_csv(path: Path, columns: Sequence[str], data) -> None:
    """results.csv: header 'time,<instance>.<variable>,...', one row per recorded point
    (readable by fmpy.util.read_csv); values with 12 significant digits."""
    import numpy as np

    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(columns) + "\n")
        if len(data):
            np.savetxt(f, data, delimiter=",", fmt="%.12g")
