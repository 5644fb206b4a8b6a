"""The port tables of ``docs/fmus.md``, generated from the interface tables.

Regenerate with ``python -c "from ckc_fmu.export.build.docs import update_docs; update_docs()"``;
a test checks that the file is current.
"""
from __future__ import annotations

import re
from pathlib import Path

from ... import bundled
from ...core.errors import RunError
from ...core.interfaces import MODEL_EXCHANGE, REGISTRY, markdown

DOCS = bundled.PACKAGE_DIR.parents[1] / "docs" / "fmus.md"  # in a clone (the wheel ships no docs)
_BLOCK_RE = re.compile(r"(<!-- ports:(\w+) -->\n)(.*?)(<!-- /ports -->)", re.S)


def render_docs(text: str) -> str:
    """``text`` with every ``<!-- ports:NAME -->...<!-- /ports -->`` block replaced by the
    Markdown table of interface NAME (``interfaces.markdown``)."""
    tables = {**REGISTRY, **MODEL_EXCHANGE}

    def sub(m: re.Match) -> str:
        if m.group(2) not in tables:
            raise RunError(f"docs block for unknown FMU {m.group(2)!r}")
        return f"{m.group(1)}{markdown(tables[m.group(2)])}\n{m.group(4)}"

    return _BLOCK_RE.sub(sub, text)


def update_docs(path: Path = DOCS) -> bool:
    """Regenerate the port tables in docs/fmus.md; True if the file changed."""
    old = path.read_text()
    new = render_docs(old)
    if new != old:
        path.write_text(new)
    return new != old
