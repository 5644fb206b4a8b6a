"""Copies of this clone's sources (and of the FMU libraries) for the build-input tests: a test
edits a copy, never the repository."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from conftest import ROOT

#: an old time [ns] the copies' files are dated (a copy is no fresh edit)
OLD_NS = 1_600_000_000 * 10**9
LIBRARIES = ("pythonfmu", "pythonfmu3")


def _ignore(folder, names):
    """Caches and build folders (fmus/build, a library's C++ build), not the package export/build."""
    return [n for n in names if n == "__pycache__" or n.endswith(".pyc")
            or n == "build" and not (Path(folder) / n / "__init__.py").is_file()]


def copy_tree(dest: Path, libraries: bool = False) -> Path:
    """``dest/src/ckc_fmu`` and ``dest/fmus`` copied from this clone (and, with ``libraries``, the
    installed pythonfmu and pythonfmu3 with their metadata in ``dest/lib``), dated :data:`OLD_NS`;
    returns dest. With ``PYTHONPATH=dest/src:dest/lib`` a Python imports them from there."""
    shutil.copytree(ROOT / "src" / "ckc_fmu", dest / "src" / "ckc_fmu", ignore=_ignore)
    shutil.copytree(ROOT / "fmus", dest / "fmus", ignore=_ignore)
    if libraries:
        from ckc_fmu.export.build.inputs import installed_package

        for name in LIBRARIES:
            package = installed_package(name)
            shutil.copytree(package, dest / "lib" / name, ignore=_ignore)
            for info in package.parent.glob(f"{name}-*.dist-info"):
                shutil.copytree(info, dest / "lib" / info.name)
    for f in dest.rglob("*"):
        os.utime(f, ns=(OLD_NS, OLD_NS), follow_symlinks=False)
    return dest


def env_for(tree: Path) -> dict:
    """The environment of a Python that imports ckc_fmu (and the libraries, if copied) from tree."""
    paths = [str(tree / "src")] + ([str(tree / "lib")] if (tree / "lib").is_dir() else [])
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}


#: run in a Python of a tree: argv = build folder, JSON list of files to edit in turn, JSON
#: list of models to build first; prints JSON {"before": stale, file: stale while edited},
#: stale = the FMUs ("2/Name", "3/Name") the up-to-date check says are not the current build
CHECK = r'''
import json, sys
from pathlib import Path
from ckc_fmu.export.build import stamp, v2, v3
stamp.RACY_NS = 0  # the edits below are recent by design: trust their stats
build, edits, first = Path(sys.argv[1]), json.loads(sys.argv[2]), json.loads(sys.argv[3])
v2.BUILDER.build_all(build, names=first)
def stale():
    out = []
    for b in (v2.BUILDER, v3.BUILDER):
        if b.folder(build).is_dir():
            out += [f"{b.fmi}/{n}" for n, t in b.tables().items()
                    if not b.is_up_to_date(t, b.folder(build) / f"{n}.fmu")]
    return sorted(out)
result = {"before": stale()}
for name in edits:
    path = Path(name)
    data = path.read_bytes()
    path.write_bytes(data + b"\n")
    result[name] = stale()
    path.write_bytes(data)
print(json.dumps(result))
'''


def stale_while_edited(tree: Path, build: Path, edits=(), build_first=()) -> dict:
    """Run :data:`CHECK` in a Python of ``tree``: which FMUs in ``build`` are stale before and
    while each file of ``edits`` is edited (an appended newline, restored afterwards)."""
    r = subprocess.run([sys.executable, "-c", CHECK, str(build), json.dumps([str(e) for e in edits]),
                        json.dumps(list(build_first))], capture_output=True, text=True, timeout=1200,
                       env=env_for(tree))
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.splitlines()[-1])


# ------------------------------------------------------------------------------------------
# the independent reading: which FMU carries a file (or is made by code) of the tree

#: the modules (in src/ckc_fmu) whose code makes or checks each FMI version's FMUs, read from the
#: builders' imports by hand (not the build folder and its lock, the version table, the docs):
#: their edits rebuild every FMU of that version
_SHARED = {"export/build/builder.py", "export/build/staging.py", "export/build/stamp.py", "export/build/inputs.py",
           "export/build/description.py", "export/build/validation.py", "export/archive.py",
           "export/nativehost.py", "export/native/python_shim_loader.h"}
BUILDERS = {
    "2": _SHARED | {"export/build/v2.py", "export/native/fmi2_python_shim.c"},
    "3": _SHARED | {"export/build/v3.py", "export/native/fmi3_python_shim.c"},
}


def archives(fmus2: dict, fmus3: dict | None = None) -> dict[str, dict[str, bytes]]:
    """label ("2/Name", "3/Name") -> {member: bytes} of the built FMUs."""
    out = {}
    for version, fmus in (("2", fmus2), ("3", fmus3 or {})):
        for name, path in fmus.items():
            with zipfile.ZipFile(path) as z:
                out[f"{version}/{name}"] = {m: z.read(m) for m in z.namelist()}
    return out


def made_from(tree: Path, f: Path, contents: dict[str, dict[str, bytes]]) -> list[str]:
    """The FMUs (labels of ``contents``) whose archive carries file ``f`` of ``tree`` (an adapter
    script under its staged name; any other source as a byte-identical member of its
    vendored package, or of the library copy, or as a binary) or whose build runs it
    (:data:`BUILDERS`)."""
    data, rel = f.read_bytes(), f.relative_to(tree).as_posix()
    out = []
    for label, members in contents.items():
        version = label.split("/")[0]
        if rel.startswith("fmus/"):
            script = re.compile(rf"resources/{re.escape(f.stem)}_[0-9a-f]{{12}}(_fmi3)?\.py")
            hit = any(script.fullmatch(m) for m in members) or \
                any(re.fullmatch(r"resources/ckc_core_[0-9a-f]{12}/[^/]+\.py", m) and b == data
                    for m, b in members.items())
        elif rel.startswith("src/ckc_fmu/"):
            inner = rel[len("src/ckc_fmu/"):]
            hit = inner in BUILDERS[version] or any(
                re.fullmatch(rf"resources/ckc_core_[0-9a-f]{{12}}/{re.escape(inner)}", m) and b == data
                for m, b in members.items())
        else:  # lib/<library>/<path>: the library's copy in the FMU, one of its binaries or sources
            inner = rel[len("lib/"):]
            hit = any(b == data and (m == f"resources/{inner}" or m.startswith("binaries/") or
                                     m.startswith("sources/") and m.rsplit("/", 1)[-1] == f.name)
                      for m, b in members.items())
        if hit:
            out.append(label)
    return sorted(out)
