"""results.csv: the recorded communication points of a run, one file format for every verb;
and the run folder they are written into, as a whole or not at all.

A file is never written in place: :func:`replacing` writes a temporary file beside it and
renames it over the old one (``os.replace``), so a process that dies while writing leaves the
earlier whole file. A run folder (:class:`RunFolder`) goes further, for the set of files one
run writes (results.csv, metrics.json, plots):

* **a lock**: ``OUT/.ckc-fmu-run.lock``, ``flock``-ed (non-blocking) for as long as the run
  writes into OUT; a second run into OUT is refused (RunError "OUT is in use by another run
  (pid N)") before it touches anything. The kernel drops the lock of a process that dies.
* **a staging folder** ``OUT/.ckc-fmu-run-<pid>.partial/`` that every output is written into,
  then :meth:`RunFolder.commit` renames each into place: first the earlier run's outputs that
  this run did not write and its metrics.json are removed, then the plots, results.csv, and
  metrics.json last. metrics.json records the row count and SHA-256 of the results.csv it
  belongs to (``recorded_rows``, ``results_sha256``). A run killed before the commit leaves
  the earlier result whole; only SIGKILL during the commit's renames (microseconds) can leave
  a results.csv without its metrics.json, which readers refuse as "not a run folder".
* a staging folder a dead run left behind is removed by the next run into OUT.

Durability against a power cut is not attempted (no fsync): the renames protect against a
process that stops, whatever the way.
"""
from __future__ import annotations

import errno
import fcntl
import hashlib
import os
import shutil
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Optional, Sequence, TypeVar

from ..core.errors import RunError

T = TypeVar("T")

#: the lock file and the staging folders' name pattern inside a run folder
LOCK_NAME = ".ckc-fmu-run.lock"
STAGING_PREFIX, STAGING_SUFFIX = ".ckc-fmu-run-", ".partial"


def write_csv(path: Path, columns: Sequence[str], data) -> None:
    """results.csv: header 'time,<instance>.<variable>,...', one row per recorded point
    (readable by fmpy.util.read_csv); values with 12 significant digits. Written through
    :func:`replacing`: never a torn file."""
    import numpy as np

    with replacing(path) as f:
        f.write(",".join(columns) + "\n")
        if len(data):
            np.savetxt(f, data, delimiter=",", fmt="%.12g")


@contextmanager
def replacing(path: Path, mode: str = "w") -> Iterator:
    """A file object on a temporary file beside ``path``; when the block ends without an
    exception it replaces ``path`` (os.replace), else it is removed. OSError as raised."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{threading.get_ident()}.tmp")
    try:
        with open(tmp, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as f:
            yield f
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def sha256_of(path: Path) -> str:
    """The SHA-256 of a file's bytes (hex): the one file digest of the run folder, the
    extraction cache's manifests and the sweep rows."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


class RunFolder:
    """One run's output folder, locked and written as a whole (see the module docstring).

        with RunFolder(out) as folder:                 # RunError if another run holds OUT
            folder.write("results.csv", lambda p: write_csv(p, columns, data))
            folder.write("metrics.json", ...)
            folder.commit(stale=("path_xy.png", ...))  # the staged files into OUT

    ``write`` and ``commit`` turn an OSError into a RunError naming the file in OUT and the OS
    error. A staging folder whose commit failed (the message names it), or that an unforeseen
    exception left, is kept until the next run into OUT.
    """

    def __init__(self, path) -> None:
        self.path = Path(path)
        self.staging = self.path / f"{STAGING_PREFIX}{os.getpid()}{STAGING_SUFFIX}"
        self._fd = None
        self._keep = False

    def __enter__(self) -> "RunFolder":
        self._fd = _lock(self.path / LOCK_NAME, self.path)
        for left in self.path.glob(f"{STAGING_PREFIX}*{STAGING_SUFFIX}"):  # from a run that died
            if left.is_dir() and not left.is_symlink():
                shutil.rmtree(left, ignore_errors=True)
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if kind is not None and not issubclass(kind, (RunError, KeyboardInterrupt)) and self.staging.is_dir():
            self._keep = True  # an unforeseen error while writing: what was staged stays for the user
        if not self._keep:
            shutil.rmtree(self.staging, ignore_errors=True)
        try:
            os.unlink(self.path / LOCK_NAME)  # unlinked while held: see _lock
        except OSError:
            pass
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None

    def staged(self, name: str) -> Path:
        """Where the output ``name`` is written before :meth:`commit` (the staging folder is made here)."""
        self.staging.mkdir(exist_ok=True)
        return self.staging / name

    def write(self, name: Optional[str], writer: Callable[[Path], T]) -> T:
        """``writer(path)`` for the output ``name`` (path: in the staging folder; name None:
        path is the staging folder, for a writer of several files); RunError naming the file in
        OUT and the OS error if it fails (the folder keeps its earlier outputs)."""
        try:
            return writer(self.staged(name) if name else self.staged("."))
        except OSError as exc:
            failed = name or (Path(exc.filename).name if exc.filename else "its outputs")
            raise RunError(f"cannot write {self.path / failed}: {_why(exc)} "
                           f"(the earlier outputs in {self.path} are unchanged)") from None

    def commit(self, stale: Sequence[str] = (), last: str = "metrics.json") -> list[str]:
        """Rename every staged file into OUT, ``last`` last, after removing the files named in
        ``stale`` (an earlier run's outputs) that this run did not write and the earlier
        ``last``; returns the names committed. RunError if a name in OUT is taken by a folder
        or a rename fails (nothing is removed before the names are checked)."""
        names = sorted(os.listdir(self.staging)) if self.staging.is_dir() else []
        order = [n for n in names if n != last] + ([last] if last in names else [])
        for n in order:
            if (self.path / n).is_dir() and not (self.path / n).is_symlink():
                self._fail(n, OSError(errno.EISDIR, os.strerror(errno.EISDIR)))
        try:
            for n in [s for s in stale if s not in names] + ([last] if last in names else []):
                _unlink_file(self.path / n)
            for n in order:
                os.replace(self.staging / n, self.path / n)
        except OSError as exc:
            self._fail(Path(exc.filename2 or exc.filename or "?").name, exc)
        if self.staging.is_dir():
            self.staging.rmdir()
        return order

    def _fail(self, name: str, exc: OSError):
        self._keep = True
        raise RunError(f"cannot write {self.path / name}: {_why(exc)} (this run's outputs are kept in "
                       f"{self.staging} until the next run into {self.path})")


def _unlink_file(path: Path) -> None:
    try:
        if not path.is_dir() or path.is_symlink():
            os.unlink(path)
    except FileNotFoundError:
        pass


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def _lock(path: Path, folder: Path) -> int:
    """Open and flock ``path`` (non-blocking), write this pid into it; returns the fd.
    RunError "FOLDER is in use by another run (pid N)" if another process holds it. The
    holder unlinks the file before it unlocks, so a lock taken on a file that is no longer
    at ``path`` is dropped and taken again on the new one."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise RunError(f"cannot lock the output folder {folder} ({path}: {_why(exc)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            raise RunError(f"{folder} is in use by another run"
                           + (f" (pid {holder})" if holder.isdigit() else "")) from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)
