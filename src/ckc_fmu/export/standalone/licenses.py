"""The licence texts a standalone FMU carries in ``documentation/licenses/``: CPython's
(``LICENSE.txt`` of the build interpreter), the FMI library's (pythonfmu's or pythonfmu3's,
from its dist-info) and the Debian copyright file of each bundled shared library (a notice
where no Debian package owns it)."""
from __future__ import annotations

import functools
import importlib.metadata
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Optional

from .interpreter import StandaloneError, stdlib_dir


@functools.lru_cache(maxsize=64)
def _debian_copyright(path: Path) -> Optional[tuple[str, str]]:
    """(package, copyright text) of the Debian package that installed path, if any."""
    if shutil.which("dpkg") is None:
        return None
    candidates = []
    for p in (str(path), str(path.resolve())):  # with and without /usr (a merged /usr)
        candidates += [p, p[4:] if p.startswith("/usr/") else "/usr" + p]
    for candidate in dict.fromkeys(candidates):
        proc = subprocess.run(["dpkg", "-S", candidate], capture_output=True, text=True)
        if proc.returncode == 0 and ":" in proc.stdout:
            pkg = proc.stdout.split(":")[0].strip()
            doc = Path("/usr/share/doc") / pkg / "copyright"
            if doc.is_file():
                return pkg, doc.read_text(errors="replace")
    return None


def _library_license(library: str) -> tuple[str, str]:
    """(file name, text) of pythonfmu's (or pythonfmu3's) licence from its dist-info."""
    dist = importlib.metadata.distribution(library)
    for f in dist.files or ():
        if f.name.upper().startswith(("LICENSE", "LICENCE", "COPYING")):
            return f.name, Path(dist.locate_file(f)).read_text(errors="replace")
    raise StandaloneError(f"the licence file of {library} {dist.version} was not found in its dist-info")


def _cpython_license() -> str:
    for f in (stdlib_dir() / "LICENSE.txt", Path(sys.base_prefix) / "LICENSE.txt"):
        if f.is_file():
            return f.read_text(errors="replace")
    raise StandaloneError(f"CPython's LICENSE.txt was not found in {stdlib_dir()}")


def licenses(library: str, deps: list[tuple[str, Path]]) -> dict[str, str]:
    out = {"CPython-LICENSE.txt": _cpython_license()}
    name, text = _library_license(library)
    out[f"{library}-{name}"] = text
    for soname, path in deps:
        found = _debian_copyright(path)
        if found:
            pkg, text = found
            out[f"{pkg}-copyright.txt"] = text
        else:
            out[f"{soname}-NOTICE.txt"] = (f"{soname} ({path}) was bundled from the build machine; its licence "
                                           f"text was not found there (no Debian package owns it).\n")
    return out
