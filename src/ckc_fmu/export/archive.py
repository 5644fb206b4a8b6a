"""Small helpers the exports share for the archives they write and read (FMU, SSP).

- :func:`xml_real`: a double as ``xs:double`` text that parses back to the same double;
  :func:`xml_value`: a value of an FMI type as the text of an XML ``start`` / ``value``.
- :func:`member_path`: where an archive member lands in its extraction folder, or None when
  it would land outside (an absolute path, ``..``): the zip path-traversal check.
- :func:`validated_replace`: write an archive beside its destination, validate it, and only
  then move it over the destination (atomically); a failed or invalid write leaves the old
  file untouched and no partial file behind.
"""
from __future__ import annotations

import math
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterable, Iterator, Optional, Union

from ..core.errors import RunError


def xml_real(value: float) -> str:
    """``value`` as ``repr`` text, with the XML schema's spelling of NaN and the infinities."""
    value = float(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "INF" if value > 0 else "-INF"
    return repr(value)


def xml_value(fmi_type: str, value) -> str:
    """``value`` of FMI type ``fmi_type`` (Real, Integer, Enumeration, Boolean, String) as XML text."""
    if fmi_type == "Real":
        return xml_real(value)
    if fmi_type == "Boolean":
        return "true" if value else "false"
    return str(int(value)) if fmi_type in ("Integer", "Enumeration") else str(value)


def member_path(folder: Union[str, Path], member: str) -> Optional[Path]:
    """The resolved path of archive member ``member`` extracted into ``folder``; None when
    it would not be strictly inside ``folder``."""
    root = Path(folder).resolve()
    target = (root / member).resolve()
    return target if root in target.parents else None


@contextmanager
def validated_replace(out: Union[str, Path], validate: Callable[[Path], Iterable],
                      what: str) -> Iterator[Path]:
    """Yield a partial path beside ``out`` to write; then validate it and move it over ``out``.

    ``validate(partial)`` returns the problems (empty when valid); with problems RunError
    ``"<what>:\\n  <problem>\\n  ..."`` is raised and ``out`` is left as it was. The partial
    file is named per process (``.<name>.<pid>.partial``), so concurrent writers never
    share one, and it is removed whatever happens.
    """
    out = Path(out)
    partial = out.with_name(f".{out.name}.{os.getpid()}.partial")
    try:
        yield partial
        problems = [str(p) for p in validate(partial)]
        if problems:
            raise RunError(f"{what}:\n  " + "\n  ".join(problems))
        os.replace(partial, out)
    finally:
        if partial.exists():
            partial.unlink()
