"""Authentication of the robot link: the pre-shared key, nonces, session keys and datagram tags.

Every datagram of an authenticated link ends in a **tag**: HMAC-SHA256 of all the bytes
before it, truncated to :data:`TAG_SIZE` bytes (128 bits, as RFC 4868 truncates it for
IPsec). The first half of the handshake (HELLO, CHALLENGE, and an ERROR answering a HELLO)
is tagged with the pre-shared key; everything from the CONFIRM on with the **session key**

    session_key = HMAC-SHA256(key, "ckc-fmu/3 session" || client nonce || server nonce || session id)

so that a datagram recorded in one session never verifies in another. Both nonces are
:data:`NONCE_SIZE` fresh random bytes (``secrets``), one from each side.

Imports only the standard library (vendored into the HardwarePlant FMU).
"""
from __future__ import annotations

import functools
import hashlib
import hmac
import os
import secrets
import stat
import struct
from typing import Callable, Optional

TAG_SIZE = 16
NONCE_SIZE = 16
MIN_KEY = 16
MAX_KEY_FILE = 4096         #: [bytes] the largest key file read

_SESSION_LABEL = b"ckc-fmu/3 session"


class KeyFileError(ValueError):
    """A key file that cannot be used (the message names the file)."""


def load_key(path: str, warn: Optional[Callable[[str], None]] = None) -> bytes:
    """The pre-shared key in file ``path``: its bytes without trailing white space (>= 16 bytes).

    Anything but a regular file (a FIFO, a device, a directory) is refused before it is opened
    for reading, and the file is opened non-blocking and checked again, so that a FIFO never
    blocks; a file of more than :data:`MAX_KEY_FILE` bytes is refused. A file that group or
    others may read or write is used, and ``warn`` (if given) gets a sentence naming it and its
    mode (as ssh warns about an unprotected key file)."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise KeyFileError(f"key file {path}: cannot read it ({exc.strerror or exc})") from None
    _check_regular(path, st.st_mode)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise KeyFileError(f"key file {path}: cannot read it ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        _check_regular(path, st.st_mode)            # replaced between the stat and the open
        if st.st_size > MAX_KEY_FILE:
            raise KeyFileError(f"key file {path}: {st.st_size} bytes is more than a key file holds "
                               f"(at most {MAX_KEY_FILE}); is it the right file?")
        raw = os.read(fd, MAX_KEY_FILE + 1)
    except OSError as exc:
        raise KeyFileError(f"key file {path}: cannot read it ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if len(raw) > MAX_KEY_FILE:
        raise KeyFileError(f"key file {path}: more than {MAX_KEY_FILE} bytes is more than a key file holds")
    key = raw.rstrip(b" \t\r\n")
    if len(key) < MIN_KEY:
        raise KeyFileError(f"key file {path}: a key needs at least {MIN_KEY} bytes, got {len(key)} (make one with "
                           f"python3 -c \"import secrets; print(secrets.token_hex(32))\" > {path})")
    if warn is not None and st.st_mode & 0o077:
        warn(permission_warning(path, st.st_mode))
    return key


def permission_warning(path: str, mode: int) -> str:
    """The warning for a key file that group or others may access (mode: its st_mode)."""
    who = " and ".join(w for w, bits in (("group", 0o070), ("others", 0o007)) if mode & bits)
    return (f"key file {path} has mode {stat.S_IMODE(mode):04o}: {who} may access it, and anyone who reads the "
            f"key can command the robot; make it readable by its owner only (chmod 600 {path})")


def _check_regular(path: str, mode: int) -> None:
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISDIR, "a directory"),
                                             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                                             (stat.S_ISSOCK, "a socket")) if test(mode)), "not a regular file")
        raise KeyFileError(f"key file {path}: is {kind}, not a regular file (a key file is a regular file of "
                           f"{MIN_KEY}..{MAX_KEY_FILE} bytes)")


def new_nonce() -> bytes:
    return secrets.token_bytes(NONCE_SIZE)


def session_key(key: bytes, client_nonce: bytes, server_nonce: bytes, session: int) -> bytes:
    msg = _SESSION_LABEL + client_nonce + server_nonce + struct.pack("!I", session & 0xFFFFFFFF)
    return hmac.new(key, msg, hashlib.sha256).digest()


class Signer:
    """HMAC-SHA256 (RFC 2104) under one key, with the key's two padded blocks hashed once.

    Per datagram this costs two SHA-256 continuations instead of a fresh ``hmac.new`` (about
    half the time: the link's tag is on every datagram, four per round trip)."""

    def __init__(self, key: bytes) -> None:
        if len(key) > _BLOCK:
            key = hashlib.sha256(key).digest()
        padded = key.ljust(_BLOCK, b"\0")
        self._inner = hashlib.sha256(padded.translate(_IPAD))
        self._outer = hashlib.sha256(padded.translate(_OPAD))

    def tag(self, data: bytes) -> bytes:
        inner = self._inner.copy()
        inner.update(data)
        outer = self._outer.copy()
        outer.update(inner.digest())
        return outer.digest()[:TAG_SIZE]


_BLOCK = 64
_IPAD = bytes(b ^ 0x36 for b in range(256))
_OPAD = bytes(b ^ 0x5C for b in range(256))


@functools.lru_cache(maxsize=16)
def signer(key: bytes) -> Signer:
    """The :class:`Signer` of ``key`` (cached: a link uses one key and one session key at a time)."""
    return Signer(key)


def tag(key: bytes, data: bytes) -> bytes:
    """The truncated HMAC-SHA256 of ``data`` under ``key``."""
    return signer(key).tag(data)


def verify(key: bytes, data: bytes, mac: bytes) -> bool:
    """True if ``mac`` is the tag of ``data`` under ``key`` (constant-time comparison)."""
    return hmac.compare_digest(tag(key, data), mac)
