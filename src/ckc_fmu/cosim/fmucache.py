"""What a run reads from its FMU files, kept between runs: model descriptions and extractions.

A run validates its scenario against each FMU's model description and then extracts and
loads each FMU; from a clone of the ``line`` study that is three zip reads, three XML parses
and three extractions before the first step, every time. Both are cached here, keyed by the
sha256 of the FMU file's contents (exact: any change of the file is another key):

* ``describe/<hash>.json``: the variables the scenario checker needs (``describe_fmu``), with
  the sha256 of that data: an entry whose data does not match is read again from the FMU;
* ``extract/<hash>/``: the unzipped FMU plus ``.ckc_model.json`` (model identifier, guid),
  its Python sources byte-compiled once for this interpreter (a pythonfmu FMU imports its
  model and vendored packages from ``resources/``; Python writes no ``__pycache__`` under
  ``PYTHONDONTWRITEBYTECODE`` or in a folder it cannot write, and would then compile every
  module at every run: measured, a tenth of a second of each run's start-up), and, written
  last, ``.ckc_manifest.json``: the size and sha256 of every file in it.

Nothing is used unchecked. Every use of an extraction compares the folder with its manifest
(:func:`verify`): a file missing, of another size, of other contents or not in the manifest
(bytecode Python wrote later beside a listed source excepted) is damage; the
entry is then moved away and made again, with a one-line warning on stderr. The contents are
hashed at the first use in a process (measured: about 3 ms per extraction of 55 files and
1.2 MB, 9 ms of the 0.9 s start-up of a ``line`` run: 1 %); a later use in the same process
compares the files' inode, size, mtime and ctime with that check (0.6 ms; ctime cannot be
set back by a user) and hashes again if any changed.

Archives are checked before anything is unpacked (:func:`check_archive`): members with an
absolute path or ``..``, more than :data:`MAX_MEMBERS` members, a member with a compression
ratio above :data:`MAX_RATIO` or more than :data:`MAX_UNZIPPED_MB` MB in all are refused
(:class:`ArchiveError`, bad input; each limit settable by its environment variable).

The cache lives in ``$CKC_FMU_CACHE_DIR``, else ``${XDG_CACHE_HOME:-~/.cache}/ckc-fmu``.
It is bounded by size (``$CKC_FMU_CACHE_MAX_MB``, default :data:`CACHE_MAX_MB`) and count
(:data:`MAX_EXTRACTIONS`, :data:`MAX_DESCRIPTIONS`; the least recently used go first) and safe
under concurrent runs: an extraction is made in a private folder and renamed into place (the
first of two racing processes wins, the other uses its copy); a run holds a shared ``flock``
on the extraction it uses until it frees the instance, and eviction removes only entries it
can lock exclusively, renaming them away first; a damaged entry is renamed away under a
cache-wide lock, only if it is still the one found damaged. Call order: :func:`extraction` ->
use the folder -> ``Extraction.release()``.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Optional

from ..core.errors import InputError
from .results import sha256_of

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locks, and so no eviction either
    fcntl = None

#: entries kept: extracted FMUs (about 1.2 MB each) and model descriptions (a few kB each)
MAX_EXTRACTIONS = 16
MAX_DESCRIPTIONS = 256
#: [MB] default bound of the extractions' total size (``$CKC_FMU_CACHE_MAX_MB``)
CACHE_MAX_MB = 512.0
#: archive limits checked before unpacking (each settable by the environment variable named)
MAX_UNZIPPED_MB = 512.0   # [MB] all members together (``$CKC_FMU_MAX_UNZIPPED_MB``)
MAX_MEMBERS = 10000       # members (``$CKC_FMU_MAX_MEMBERS``)
MAX_RATIO = 100.0         # uncompressed / compressed size of a member (``$CKC_FMU_MAX_RATIO``) ...
RATIO_FROM = 1 << 20      # [bytes] ... checked for members larger than this (small files may compress well)
CACHE_VARIABLE = "CKC_FMU_CACHE_DIR"
SIZE_VARIABLE = "CKC_FMU_CACHE_MAX_MB"
UNZIPPED_VARIABLE = "CKC_FMU_MAX_UNZIPPED_MB"
MEMBERS_VARIABLE = "CKC_FMU_MAX_MEMBERS"
RATIO_VARIABLE = "CKC_FMU_MAX_RATIO"
MB = 1 << 20
_MODEL = ".ckc_model.json"
_MANIFEST = ".ckc_manifest.json"
_LOCK = ".lock"
_DISCARD_LOCK = ".discard.lock"
_STALE_NEW = 3600.0  # [s] an unlocked extraction in progress this old was abandoned (a killed run)
_HASHES: dict[tuple, str] = {}
_CHECKED: set[tuple] = set()
_VERIFIED: dict[str, tuple] = {}


class ArchiveError(InputError):
    """An FMU archive refused before unpacking (no zip, a member outside, too large): exit 2."""


def root() -> Path:
    chosen = os.environ.get(CACHE_VARIABLE)
    if chosen:
        return Path(chosen).expanduser()
    from ..bundled import user_cache_dir

    return user_cache_dir()


def _limit(variable: str, default: float) -> float:
    """A positive number from the environment variable, else ``default`` (InputError if malformed)."""
    text = os.environ.get(variable, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0 or value == float("inf"):
        raise InputError(f"{variable}={text!r}: expected a positive number")
    return value


def content_hash(fmu: Path) -> str:
    """sha256 of the file (memoized per process by path, size, mtime and inode)."""
    st = os.stat(fmu)
    key = (str(Path(fmu).resolve()), st.st_size, st.st_mtime_ns, st.st_ino)
    if key not in _HASHES:
        _HASHES[key] = sha256_of(fmu)
    return _HASHES[key]


def _warn(message: str) -> None:
    print(f"ckc-fmu: warning: {message}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# archives

def check_archive(fmu: Path) -> None:
    """Refuse (ArchiveError naming the file and the limit) an archive that is no zip, has a
    member outside its folder (absolute path, ``..``, a drive letter or backslash), more than
    MAX_MEMBERS members, a member above MAX_RATIO or more than MAX_UNZIPPED_MB in all, all
    read from the zip's directory before anything is unpacked (memoized per process)."""
    fmu = Path(fmu)
    limits = (_limit(MEMBERS_VARIABLE, MAX_MEMBERS), _limit(RATIO_VARIABLE, MAX_RATIO),
              _limit(UNZIPPED_VARIABLE, MAX_UNZIPPED_MB))
    try:
        key = (content_hash(fmu), limits)
    except OSError as exc:
        raise ArchiveError(f"{fmu}: cannot read it ({exc.strerror or exc})") from None
    if key in _CHECKED:
        return
    members, ratio, total_mb = limits
    try:
        with zipfile.ZipFile(fmu) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise ArchiveError(f"{fmu}: not a zip archive (an FMU is one): {exc}") from None
    if len(infos) > members:
        raise ArchiveError(f"{fmu}: refused: {len(infos)} members, more than the limit of {members:g} "
                           f"({MEMBERS_VARIABLE})")
    total = 0
    for info in infos:
        if not _safe_name(info.filename):
            raise ArchiveError(f"{fmu}: refused: member {info.filename!r} would be unpacked outside "
                               f"its folder (an absolute path or '..')")
        if info.filename in (_LOCK, _MANIFEST, _MODEL):
            raise ArchiveError(f"{fmu}: refused: member {info.filename!r} has a name the extraction "
                               f"cache keeps for itself")
        size, packed = info.file_size, max(info.compress_size, 1)
        if size > RATIO_FROM and size > ratio * packed:
            raise ArchiveError(f"{fmu}: refused (a zip bomb?): member {info.filename} would unpack to "
                               f"{size / MB:.0f} MB at a compression ratio of {size / packed:.0f}:1, "
                               f"above the limit of {ratio:g}:1 ({RATIO_VARIABLE})")
        total += size
    if total > total_mb * MB:
        raise ArchiveError(f"{fmu}: refused: it would unpack to {total / MB:.1f} MB, more than the limit of "
                           f"{total_mb:g} MB ({UNZIPPED_VARIABLE})")
    _CHECKED.add(key)


def _safe_name(name: str) -> bool:
    """A member name that lands strictly inside the extraction folder."""
    path = PurePosixPath(name)
    return bool(name) and "\\" not in name and ":" not in name and not path.is_absolute() \
        and ".." not in path.parts and path.parts != ()


def unzip(fmu: Path, folder: Path) -> None:
    """Unpack a checked archive (:func:`check_archive`) into ``folder``; a member that
    unpacks to more than its directory entry says (a lying header) is refused."""
    check_archive(fmu)
    with zipfile.ZipFile(fmu) as z:
        for info in z.infolist():
            target = folder.joinpath(*PurePosixPath(info.filename).parts)
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            written = 0
            with z.open(info) as src, open(target, "wb") as dst:
                for block in iter(lambda: src.read(1 << 20), b""):
                    written += len(block)
                    if written > info.file_size:
                        raise ArchiveError(f"{fmu}: refused: member {info.filename} unpacks to more than "
                                           f"its {info.file_size} bytes")
                    dst.write(block)


def private_extraction(fmu: Path) -> tuple[str, str]:
    """(folder, model identifier): ``fmu`` checked and unpacked into a new temporary folder
    (the caller removes it), for a run that cannot use the cache."""
    from fmpy import read_model_description

    folder = Path(tempfile.mkdtemp(prefix="ckc-fmu-"))
    try:
        unzip(fmu, folder)
        md = read_model_description(str(folder / "modelDescription.xml"), validate=False)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return str(folder), md.coSimulation.modelIdentifier if md.coSimulation else ""


# ---------------------------------------------------------------------------------------------
# model descriptions

def _data_digest(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def cached_description(fmu: Path) -> Optional[dict]:
    """The stored description of this file's contents; None on a miss or a damaged entry
    (with a warning), after checking the archive (ArchiveError) so that it is read only when safe."""
    path = root() / "describe" / f"{content_hash(fmu)}.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        if not isinstance(exc, FileNotFoundError):
            _warn(f"the cached model description of {fmu} ({path}) was damaged; read again from the FMU")
        check_archive(fmu)
        return None
    if isinstance(stored, dict) and "sha256" not in stored and "variables" in stored:
        check_archive(fmu)  # an older ckc-fmu's entry (no digest): read again, replaced when stored
        return None
    if isinstance(stored, dict) and stored.get("sha256") == _data_digest(stored.get("data")):
        try:
            os.utime(path)  # most recently used
        except OSError:
            pass
        return stored["data"]
    _warn(f"the cached model description of {fmu} ({path}) was damaged; read again from the FMU")
    check_archive(fmu)
    return None


def store_description(fmu: Path, data: dict) -> None:
    """Store a description with its digest (atomically; a failure to write only costs the next run a parse)."""
    folder = root() / "describe"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump({"sha256": _data_digest(data), "data": data}, f)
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


def _held(final: Path) -> Optional[int]:
    """A shared lock on the entry at ``final`` (its descriptor), or None when there is none
    there (missing, or evicted / replaced while locking)."""
    try:
        fd = os.open(final / _LOCK, os.O_RDONLY)
    except OSError:
        return None
    _lock_shared(fd)
    try:
        if os.stat(final / _LOCK).st_ino == os.fstat(fd).st_ino:  # still the entry in place
            return fd
    except OSError:
        pass
    os.close(fd)
    return None


def extraction(fmu: Path) -> Extraction:
    """The cached extraction of ``fmu`` (made on a miss, made again when damaged), verified
    and locked shared for the caller."""
    base = root() / "extract"
    final = base / content_hash(fmu)[:32]
    for _ in range(4):  # an entry evicted or found damaged between finding and locking it is made again
        if not final.exists():
            _extract_into(fmu, base, final)
        fd = _held(final)
        if fd is None:
            if final.is_dir() and not (final / _LOCK).exists():  # damaged: no lock file
                _discard(base, final, None, fmu, f"{_LOCK}: missing")
            continue
        problem = verify(final)
        if problem is None:
            try:
                model = json.loads((final / _MODEL).read_text(encoding="utf-8"))
                _touch(final / _LOCK)  # most recently used
                return Extraction(final, model["modelIdentifier"], model["guid"], fd)
            except (OSError, ValueError, KeyError, TypeError) as exc:  # changed since verified
                problem = f"{_MODEL}: {exc}"
        _discard(base, final, fd, fmu, problem)
    raise OSError(f"cannot keep an extraction of {fmu} in {base} (evicted or damaged while starting four times)")


def _touch(path: Path) -> None:
    """Mark as most recently used (not possible in a read-only cache, which is still used)."""
    try:
        os.utime(path)
    except OSError:
        pass


def verify(folder: Path) -> Optional[str]:
    """None if the extraction in ``folder`` is its manifest's, else what is wrong (one line:
    the file first found missing, resized, changed or added)."""
    try:
        manifest = json.loads((folder / _MANIFEST).read_text(encoding="utf-8"))
        files = {name: (int(size), str(digest)) for name, (size, digest) in manifest["files"].items()}
    except FileNotFoundError:
        return f"{_MANIFEST}: missing (an older ckc-fmu's or an incomplete extraction)"
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        return f"{_MANIFEST}: unreadable ({exc})"
    seen = {}
    try:
        for name, st in _walk(folder):
            if name in files:
                seen[name] = st
            elif not _later_bytecode(name, files):
                return f"{name}: not in the FMU"
    except OSError as exc:  # moved away or changed while walking it
        return f"{exc.filename}: {exc.strerror or exc}"
    for name, (size, _digest) in files.items():
        st = seen.get(name)
        if st is None:
            return f"{name}: missing"
        if st.st_size != size:
            return f"{name}: {st.st_size} bytes, {size} when extracted"
    stamp = tuple((name, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns) for name, st in sorted(seen.items()))
    if _VERIFIED.get(str(folder)) == stamp:  # hashed in this process, nothing touched since
        return None
    for name, (_size, digest) in files.items():
        try:
            if sha256_of(folder / name) != digest:
                return f"{name}: contents changed (same size)"
        except OSError as exc:
            return f"{name}: {exc.strerror or exc}"
    _VERIFIED[str(folder)] = stamp
    return None


def _walk(folder: Path, prefix: str = ""):
    """(posix name relative to folder, lstat) of every file under it but the lock and manifest."""
    with os.scandir(folder) as it:
        for entry in it:
            name = prefix + entry.name
            if entry.is_dir(follow_symlinks=False):
                yield from _walk(Path(entry.path), name + "/")
            elif name not in (_LOCK, _MANIFEST):
                yield name, entry.stat(follow_symlinks=False)


def _later_bytecode(name: str, files: dict) -> bool:
    """Bytecode that Python wrote after the extraction beside a listed source (another Python
    version's, or ``-O``'s ``opt-1``); Python checks it against that source, itself verified."""
    p = PurePosixPath(name)
    parts = p.name.split(".")
    if p.parent.name != "__pycache__" or len(parts) < 3 or parts[-1] != "pyc":
        return False
    return (p.parent.parent / f"{parts[0]}.py").as_posix() in files


def _write_manifest(folder: Path) -> None:
    """``.ckc_manifest.json``: size and sha256 of every file (written last: it marks a whole entry)."""
    files = {name: [st.st_size, sha256_of(folder / name)] for name, st in _walk(folder)}
    tmp = folder / f"{_MANIFEST}.tmp"
    record = {"tag": sys.implementation.cache_tag or "", "bytes": sum(v[0] for v in files.values()), "files": files}
    tmp.write_text(json.dumps(record), encoding="utf-8")
    os.replace(tmp, folder / _MANIFEST)


def _extract_into(fmu: Path, base: Path, final: Path) -> None:
    from fmpy import read_model_description

    check_archive(fmu)
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=base, prefix=".new-"))
    lock = os.open(tmp / _LOCK, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        _lock_exclusive_now(lock)  # an extraction in progress: the sweep leaves it alone
        unzip(fmu, tmp)
        _byte_compile(tmp / "resources", final / "resources")
        md = read_model_description(str(tmp / "modelDescription.xml"), validate=False)
        cs = md.coSimulation  # None for a model-exchange-only FMU (the slaves refuse it by name)
        (tmp / _MODEL).write_text(json.dumps({"modelIdentifier": cs.modelIdentifier if cs else "",
                                              "guid": md.guid}), encoding="utf-8")
        _write_manifest(tmp)
        os.rename(tmp, final)
    except OSError:
        if not (final / _MANIFEST).is_file():  # not a lost race: a real failure
            raise
    finally:
        os.close(lock)
        shutil.rmtree(tmp, ignore_errors=True)
    _evict_extractions(base, final)


def _discard(base: Path, final: Path, fd: Optional[int], fmu: Path, problem: str) -> None:
    """Move the damaged entry at ``final`` away (if it is still the one found damaged: the one
    locked by ``fd``, or one without a lock file) and say so; removed now if nobody else holds it."""
    moved = None
    with _cache_lock(base):
        try:
            same = (os.stat(final / _LOCK).st_ino == os.fstat(fd).st_ino) if fd is not None \
                else (final.is_dir() and not (final / _LOCK).exists())
        except OSError:
            same = False
        if same:
            moved = base / f".bad-{os.getpid()}-{time.monotonic_ns()}-{final.name}"
            try:
                os.rename(final, moved)
            except OSError:
                moved = None
    if moved is not None:
        _warn(f"the cached extraction of {fmu} ({final}) was damaged ({problem}); re-extracted")
        if fd is None or _lock_exclusive_now(fd):
            shutil.rmtree(moved, ignore_errors=True)
    if fd is not None:
        os.close(fd)


class _cache_lock:
    """An exclusive lock on the cache folder's discard lock (blocking; no-op without flock)."""

    def __init__(self, base: Path) -> None:
        self.fd = os.open(base / _DISCARD_LOCK, os.O_CREAT | os.O_RDWR, 0o644)

    def __enter__(self):
        if fcntl is not None:
            fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc) -> None:
        os.close(self.fd)


def _byte_compile(resources: Path, named: Path) -> None:
    """Write the ``__pycache__`` of every Python source under ``resources`` (tracebacks name
    them under ``named``, the folder they are renamed to). Best effort: a source this
    interpreter cannot compile (another Python's FMU) is left to be compiled, or not, on import."""
    if not resources.is_dir():
        return
    import compileall

    compileall.compile_dir(str(resources), ddir=str(named), quiet=2, workers=1)


def _entry_bytes(entry: Path) -> int:
    """[bytes] of an extraction: its manifest's sum (and the manifest), else what is on disk."""
    try:
        return int(json.loads((entry / _MANIFEST).read_text(encoding="utf-8"))["bytes"]) + \
            (entry / _MANIFEST).stat().st_size
    except (OSError, ValueError, KeyError, TypeError):
        return sum(st.st_size for _n, st in _walk(entry))


def _evict_extractions(base: Path, keep_this: Path) -> None:
    """Remove the least recently used extractions that nobody holds while there are more than
    MAX_EXTRACTIONS or they take more than the size bound (``keep_this`` stays), and leftovers."""
    _sweep(base)
    limit = _limit(SIZE_VARIABLE, CACHE_MAX_MB) * MB
    entries = [p for p in base.iterdir() if p.is_dir() and not p.name.startswith(".")]
    entries.sort(key=lambda p: (p / _LOCK).stat().st_mtime_ns if (p / _LOCK).exists() else 0)
    sizes = {p: _entry_bytes(p) for p in entries}
    count, total = len(entries), sum(sizes.values())
    for entry in entries:
        if count <= MAX_EXTRACTIONS and total <= limit:
            break
        if entry != keep_this and _remove_unused(base, entry):
            count, total = count - 1, total - sizes[entry]


def _remove_unused(base: Path, entry: Path) -> bool:
    """Rename away and remove ``entry`` if nobody holds it; True if it went."""
    try:
        fd = os.open(entry / _LOCK, os.O_RDONLY)
    except OSError:
        return False
    try:
        if _lock_exclusive_now(fd):  # nobody is using it
            trash = base / f".old-{os.getpid()}-{entry.name}"
            os.rename(entry, trash)
            shutil.rmtree(trash, ignore_errors=True)
            return True
    except OSError:
        pass
    finally:
        os.close(fd)
    return False


def _sweep(base: Path) -> None:
    """Remove what was left behind: damaged entries moved away while in use, and extractions
    of killed runs (unlocked, or without a lock file and older than an hour)."""
    for p in base.iterdir():
        if not (p.is_dir() and p.name.startswith((".bad-", ".old-", ".new-"))):
            continue
        try:
            fd = os.open(p / _LOCK, os.O_RDONLY)
        except OSError:
            try:
                if p.name.startswith(".new-") and time.time() - p.stat().st_mtime < _STALE_NEW:
                    continue
            except OSError:
                continue
            shutil.rmtree(p, ignore_errors=True)
            continue
        try:
            if _lock_exclusive_now(fd):
                shutil.rmtree(p, ignore_errors=True)
        finally:
            os.close(fd)
