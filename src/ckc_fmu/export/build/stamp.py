"""What an FMU build is made from, the hash of it, and the stamp that makes the up-to-date
check a few stat calls.

A build's **inputs** (:class:`BuildInputs`) are files, each named by a source tree and a path
inside it (so two trees with the same contents give the same hash), and values that are not
files (the interface table, the ckc-fmu version, the interpreter the native shim loads, the
compiler). One function names them for every FMI version (:func:`.inputs.build_inputs`, from
the version's :class:`.builder.Builder`); the hash and the stamp both derive from that list,
nothing else names an input.

* :func:`digest`: sha256 over every value and the bytes of every file (exact).
* The **stamp** (``.<Model>.fmu.stamp.json`` beside the FMU) records the hash, the folder of
  every source tree, the values, and the stats (mtime, ctime, size, inode) of every input file,
  taken *before* their contents were hashed, and of the FMU. It is current when the trees and
  the values are the stamped ones and no stat changed: a stamp written from another source
  tree (a build folder shared by a clone and a worktree) is never current. A file changed
  less than :data:`RACY_NS` before the stats were taken is not trusted by its stats (a second
  change within the file system's timestamp resolution, of the same size, would leave them
  equal): until a later stamp, the check hashes.
* :func:`is_up_to_date`: a current stamp answers (stat calls only); else the hash is compared
  with the one recorded in the FMU, and the FMU is stamped when they agree.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import time
from pathlib import Path
from typing import Callable, Iterable, Optional

#: a file changed this little before the stamp's stats [ns] is checked by its hash, not its stats
RACY_NS = 2_000_000_000
#: the stamp beside an FMU in its build folder
STAMP = ".{}.stamp.json"
#: the stamp's layout; a stamp of another layout is never current
FORMAT = 2


@dataclasses.dataclass
class BuildInputs:
    """Everything one FMU build's contents depend on.

    roots : {tree: folder}   the source trees the files are read from
    values : {name: str}     the inputs that are not files
    list_files : () -> iterable of (tree, path inside it, '/'-separated)
        the input files; called once, when first needed (naming them reads sources: the
        closure of the vendored modules), never by a check that a current stamp answers
    """

    roots: dict[str, Path]
    values: dict[str, str]
    list_files: Callable[[], Iterable[tuple[str, str]]]

    @functools.cached_property
    def files(self) -> list[tuple[str, str]]:
        """The input files, (tree, path) sorted."""
        files = sorted(set(self.list_files()))
        unknown = {tree for tree, _path in files} - set(self.roots)
        if unknown:
            raise ValueError(f"input files in unknown source trees {sorted(unknown)}")
        return files

    def path(self, tree: str, name: str) -> Path:
        return self.roots[tree] / name


def digest(inputs: BuildInputs) -> str:
    """sha256 over every value and every file's bytes, each keyed by its name (not its folder)."""
    h = hashlib.sha256()
    for key in sorted(inputs.values):
        _update(h, f"value:{key}", inputs.values[key].encode())
    for tree, name in inputs.files:
        _update(h, f"file:{tree}:{name}", inputs.path(tree, name).read_bytes())
    return h.hexdigest()


def _update(h, key: str, data: bytes) -> None:
    for part in (key.encode(), data):  # length-prefixed: no two different inputs hash alike
        h.update(len(part).to_bytes(8, "little") + part)


def _stat(path: Path) -> list[int]:
    st = os.stat(path)
    return [st.st_mtime_ns, st.st_ctime_ns, st.st_size, st.st_ino]


def snapshot(inputs: BuildInputs) -> dict:
    """The stats of every input file and when they were taken; take it before reading them."""
    taken = time.time_ns()
    return {"taken_ns": taken, "files": [[tree, name, *_stat(inputs.path(tree, name))]
                                         for tree, name in inputs.files]}


def stamp_path(target: Path) -> Path:
    return target.with_name(STAMP.format(target.name))


def _roots(inputs: BuildInputs) -> dict[str, str]:
    return {tree: str(folder) for tree, folder in inputs.roots.items()}


def write_stamp(inputs: BuildInputs, target: Path, hash_: str, snap: dict) -> None:
    """Stamp the FMU at ``target`` as the build of inputs with hash ``hash_`` whose files had
    the stats ``snap`` (:func:`snapshot`, taken before they were hashed)."""
    stamp = {"format": FORMAT, "hash": hash_, "roots": _roots(inputs), "values": inputs.values,
             "fmu": _stat(target), **snap}
    tmp = stamp_path(target).with_suffix(f".{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(stamp))
        os.replace(tmp, stamp_path(target))
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


def stamp_is_current(inputs: BuildInputs, target: Path) -> bool:
    """True when the FMU at ``target`` has the stamped stats, the source trees and values are
    the stamped ones, and every stamped file has its stamped stats and was not changed within
    :data:`RACY_NS` before they were taken (reads the stamp and stats files, nothing else)."""
    try:
        stamp = json.loads(stamp_path(target).read_text())
        if (stamp["format"] != FORMAT or stamp["fmu"] != _stat(target) or stamp["roots"] != _roots(inputs)
                or stamp["values"] != inputs.values):
            return False
        recent = stamp["taken_ns"] - RACY_NS
        for tree, name, *stats in stamp["files"]:
            if stats[1] >= recent or _stat(inputs.path(tree, name)) != stats:  # stats[1]: ctime
                return False
        return True
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return False


def is_up_to_date(inputs: BuildInputs, target: Path, recorded: Callable[[Path], Optional[str]]) -> bool:
    """Whether the FMU at ``target`` is the build of ``inputs``: by its stamp when nothing was
    touched, else exactly, by :func:`digest` against ``recorded(target)`` (the hash the FMU
    carries), stamping it when they agree so that the next check is quick again. The stamp
    lists every file of the vendored closure, so a change of the closure (a new import)
    touches a listed file first."""
    if not target.is_file():
        return False
    if stamp_is_current(inputs, target):
        return True
    snap = snapshot(inputs)
    hash_ = digest(inputs)
    if recorded(target) != hash_:
        return False
    try:
        write_stamp(inputs, target, hash_, snap)
    except OSError:  # a read-only build folder: the answer stands, the next check hashes again
        pass
    return True
