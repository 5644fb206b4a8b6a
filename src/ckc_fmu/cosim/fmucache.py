"""What a run reads from its FMU files, kept between runs: model descriptions and extractions.

A run validates its scenario against each FMU's model description and then extracts and
loads each FMU; from a clone of the ``line`` study that is three zip reads, three XML parses
and three extractions before the first step, every time. Both are cached here, keyed by the
sha256 of the FMU file's contents (exact: any change of the file is another key):

* ``describe/<hash>.json``: the variables the scenario checker needs (``describe_fmu``);
* ``extract/<hash>/``: the unzipped FMU plus ``.ckc_model.json`` (model identifier, guid),
  its Python sources byte-compiled once for this interpreter (a pythonfmu FMU imports its
  model and vendored packages from ``resources/``; Python writes no ``__pycache__`` under
  ``PYTHONDONTWRITEBYTECODE`` or in a folder it cannot write, and would then compile every
  module at every run: measured, a tenth of a second of each run's start-up).

The cache lives in ``$CKC_FMU_CACHE_DIR``, else ``${XDG_CACHE_HOME:-~/.cache}/ckc-fmu``.
It is bounded (:data:`MAX_EXTRACTIONS`, :data:`MAX_DESCRIPTIONS`; the least recently used
go first) and safe under concurrent runs: an extraction is made in a private folder and
renamed into place (the first of two racing processes wins, the other uses its copy); a run
holds a shared ``flock`` on the extraction it uses until it frees the instance, and eviction
removes only entries it can lock exclusively, renaming them away first. Call order:
:func:`extraction` -> use the folder -> ``Extraction.release()``.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locks, and so no eviction either
    fcntl = None

#: entries kept: extracted FMUs (about 1 MB each) and model descriptions (a few kB each)
MAX_EXTRACTIONS = 16
MAX_DESCRIPTIONS = 256
CACHE_VARIABLE = "CKC_FMU_CACHE_DIR"
_MODEL = ".ckc_model.json"
_LOCK = ".lock"
_HASHES: dict[tuple, str] = {}


def root() -> Path:
    chosen = os.environ.get(CACHE_VARIABLE)
    if chosen:
        return Path(chosen).expanduser()
    from ..bundled import user_cache_dir

    return user_cache_dir()


def content_hash(fmu: Path) -> str:
    """sha256 of the file (memoized per process by path, size, mtime and inode)."""
    st = os.stat(fmu)
    key = (str(Path(fmu).resolve()), st.st_size, st.st_mtime_ns, st.st_ino)
    if key not in _HASHES:
        h = hashlib.sha256()
        with open(fmu, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        _HASHES[key] = h.hexdigest()
    return _HASHES[key]


# ---------------------------------------------------------------------------------------------
# model descriptions

def cached_description(fmu: Path) -> Optional[dict]:
    """The stored description of this file's contents (None on a miss or a damaged entry)."""
    path = root() / "describe" / f"{content_hash(fmu)}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        os.utime(path)  # most recently used
        return data
    except (OSError, ValueError):
        return None


def store_description(fmu: Path, data: dict) -> None:
    """Store a description (atomically; a failure to write only costs the next run a parse)."""
    folder = root() / "describe"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f)
        os.replace(tmp, folder / f"{content_hash(fmu)}.json")
        _evict_files(folder, MAX_DESCRIPTIONS)
    except OSError:
        pass


def _evict_files(folder: Path, keep: int) -> None:
    files = sorted(folder.glob("*.json"), key=lambda p: p.stat().st_mtime_ns if p.exists() else 0)
    for f in files[:max(0, len(files) - keep)]:
        try:
            f.unlink()
        except OSError:
            pass


# ---------------------------------------------------------------------------------------------
# extractions

@dataclass
class Extraction:
    """An extracted FMU in use: ``folder``, ``model_identifier``, ``guid``; holds a shared lock
    on the folder until :meth:`release`."""

    folder: Path
    model_identifier: str
    guid: str
    _fd: Optional[int] = None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # drops the shared lock
            self._fd = None


def _lock_shared(fd: int) -> None:
    if fcntl is not None:
        fcntl.flock(fd, fcntl.LOCK_SH)


def _lock_exclusive_now(fd: int) -> bool:
    """An exclusive lock if nobody holds the file (False without waiting otherwise)."""
    if fcntl is None:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def extraction(fmu: Path) -> Extraction:
    """The cached extraction of ``fmu`` (made on a miss), locked shared for the caller."""
    base = root() / "extract"
    final = base / content_hash(fmu)[:32]
    for _ in range(3):  # an entry evicted between finding and locking it is made again
        if not (final / _MODEL).is_file():
            _extract_into(fmu, base, final)
        try:
            fd = os.open(final / _LOCK, os.O_RDONLY)
        except FileNotFoundError:
            continue
        _lock_shared(fd)
        if (final / _MODEL).is_file():  # still in place after the lock: it is ours to use
            os.utime(final / _LOCK)
            model = json.loads((final / _MODEL).read_text(encoding="utf-8"))
            return Extraction(final, model["modelIdentifier"], model["guid"], fd)
        os.close(fd)
    raise OSError(f"cannot keep an extraction of {fmu} in {base} (evicted while starting three times)")


def _extract_into(fmu: Path, base: Path, final: Path) -> None:
    from fmpy import extract, read_model_description

    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=base, prefix=".new-"))
    try:
        extract(str(fmu), unzipdir=str(tmp))
        _byte_compile(tmp / "resources", final / "resources")
        md = read_model_description(str(tmp / "modelDescription.xml"), validate=False)
        cs = md.coSimulation  # None for a model-exchange-only FMU (the slaves refuse it by name)
        (tmp / _MODEL).write_text(json.dumps({"modelIdentifier": cs.modelIdentifier if cs else "",
                                              "guid": md.guid}), encoding="utf-8")
        (tmp / _LOCK).touch()
        os.rename(tmp, final)
    except OSError:
        if not (final / _MODEL).is_file():  # not a lost race: a real failure
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    _evict_extractions(base, final)


def _byte_compile(resources: Path, named: Path) -> None:
    """Write the ``__pycache__`` of every Python source under ``resources`` (tracebacks name
    them under ``named``, the folder they are renamed to). Best effort: a source this
    interpreter cannot compile (another Python's FMU) is left to be compiled, or not, on import."""
    if not resources.is_dir():
        return
    import compileall

    compileall.compile_dir(str(resources), ddir=str(named), quiet=2, workers=1)


def _evict_extractions(base: Path, keep_this: Path) -> None:
    """Remove the least recently used extractions beyond MAX_EXTRACTIONS that nobody holds."""
    entries = [p for p in base.iterdir() if p.is_dir() and not p.name.startswith(".") and p != keep_this]
    entries.sort(key=lambda p: (p / _LOCK).stat().st_mtime_ns if (p / _LOCK).exists() else 0)
    for entry in entries[:max(0, len(entries) + 1 - MAX_EXTRACTIONS)]:
        try:
            fd = os.open(entry / _LOCK, os.O_RDONLY)
        except OSError:
            continue
        try:
            if _lock_exclusive_now(fd):  # nobody is using it
                trash = base / f".old-{os.getpid()}-{entry.name}"
                os.rename(entry, trash)
                shutil.rmtree(trash, ignore_errors=True)
        except OSError:
            pass
        finally:
            os.close(fd)
