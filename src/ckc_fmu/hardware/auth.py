"""Authentication of the robot link: the pre-shared key, nonces, session keys and datagram tags.

Every datagram of an authenticated link ends in a **tag**: HMAC-SHA256 of all the bytes
before it, truncated to :data:`TAG_SIZE` bytes (128 bits, as RFC 4868 truncates it for
IPsec). The handshake (HELLO, WELCOME, and an ERROR answering a HELLO) is tagged with the
pre-shared key; everything inside a session with the **session key**

    session_key = HMAC-SHA256(key, "ckc-fmu/2 session" || client nonce || server nonce || session id)

so that a datagram recorded in one session never verifies in another. Both nonces are
:data:`NONCE_SIZE` fresh random bytes (``secrets``), one from each side.

Imports only the standard library (vendored into the HardwarePlant FMU).
"""
from __future__ import annotations

import functools
import hashlib
import hmac
import secrets
import struct

TAG_SIZE = 16
NONCE_SIZE = 16
MIN_KEY = 16

_SESSION_LABEL = b"ckc-fmu/2 session"


class KeyFileError(ValueError):
    """A key file that cannot be used (the message names the file)."""


def load_key(path: str) -> bytes:
    """The pre-shared key in file ``path``: its bytes without trailing white space (>= 16 bytes)."""
    try:
        with open(path, "rb") as fh:
            key = fh.read(4096).rstrip(b" \t\r\n")
    except OSError as exc:
        raise KeyFileError(f"key file {path}: cannot read it ({exc.strerror or exc})") from None
    if len(key) < MIN_KEY:
        raise KeyFileError(f"key file {path}: a key needs at least {MIN_KEY} bytes, got {len(key)} (make one with "
                        f"python3 -c \"import secrets; print(secrets.token_hex(32))\" > {path})")
    return key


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
