"""The shared libraries a standalone runtime bundles and what it needs of the target machine:
the closure (from ``ldd``) of the non-glibc libraries that libpython and the extension modules
link, in the order the shim loads them, and the newest ``GLIBC_2.x`` / ``GLIBCXX_3.4.x``
symbol versions the bundled binaries ask for."""
from __future__ import annotations

import functools
import re
import subprocess
from pathlib import Path
from typing import Optional

from .interpreter import StandaloneError

#: the libraries that count as the C library: the target machine has them (glibc)
GLIBC = ("libc.so", "libm.so", "libmvec.so", "libpthread.so", "libdl.so", "librt.so", "libutil.so",
         "libresolv.so", "libanl.so", "ld-linux", "linux-vdso", "libnsl.so", "libcrypt.so")
#: the C++ runtime pythonfmu's binary links (not bundled: a second copy in a C++ host would clash)
CXX = ("libstdc++.so", "libgcc_s.so")


@functools.lru_cache(maxsize=256)
def _ldd(binary: Path) -> dict[str, Optional[Path]]:
    """The shared libraries binary needs (soname -> resolved path), transitively, from ldd."""
    try:
        proc = subprocess.run(["ldd", str(binary)], capture_output=True, text=True, timeout=60)
    except OSError as exc:
        raise StandaloneError(f"running ldd on {binary} failed: {exc}") from None
    out = {}
    for line in proc.stdout.splitlines():
        m = re.match(r"\s*(\S+)\s+=>\s+(\S+)?", line)
        if m:
            out[m.group(1)] = Path(m.group(2)) if m.group(2) and m.group(2) != "not" else None
    return out


def _is_system(soname: str) -> bool:
    return soname.startswith(GLIBC) or soname.startswith(CXX)


def dependencies(binaries: list[Path]) -> list[tuple[str, Path]]:
    """(soname, path) of the non-glibc shared libraries the binaries need, each after the ones
    it needs itself (the shim loads them in this order)."""
    needs: dict[str, tuple[Path, set[str]]] = {}
    todo = [(None, b) for b in binaries]
    while todo:
        soname, path = todo.pop()
        deps = {n: p for n, p in _ldd(path).items() if not _is_system(n)}
        missing = [n for n, p in deps.items() if p is None]
        if missing:
            raise StandaloneError(f"{path} needs {', '.join(missing)}, which the loader cannot find here")
        if soname is not None:
            needs[soname] = (path, set(deps))
        todo += [(n, p) for n, p in deps.items() if n not in needs and n != soname]
    order: list[str] = []

    def visit(name: str, seen: tuple = ()) -> None:
        if name in order or name in seen:
            return
        for dep in sorted(needs[name][1]):
            if dep in needs:
                visit(dep, seen + (name,))
        order.append(name)

    for name in sorted(needs):
        visit(name)
    return [(n, needs[n][0]) for n in order]


_GLIBC_RE = re.compile(rb"GLIBC_(2\.[0-9]+(?:\.[0-9]+)?)\x00")
_GLIBCXX_RE = re.compile(rb"GLIBCXX_(3\.4(?:\.[0-9]+)*)\x00")


def _newest(data: bytes, pattern: re.Pattern) -> Optional[str]:
    found = {m.decode() for m in pattern.findall(data)}
    return max(found, key=lambda v: tuple(int(p) for p in v.split("."))) if found else None


def symbol_versions(blobs: list[bytes]) -> dict[str, Optional[str]]:
    """The newest GLIBC_ and GLIBCXX_ symbol versions the binaries ask for."""
    data = b"\x00".join(blobs)
    return {"glibc": _newest(data, _GLIBC_RE), "glibcxx": _newest(data, _GLIBCXX_RE)}
