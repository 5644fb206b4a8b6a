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


def tag(key: bytes, data: bytes) -> bytes:
    """The truncated HMAC-SHA256 of ``data`` under ``key``."""
    return hmac.new(key, data, hashlib.sha256).digest()[:TAG_SIZE]


def verify(key: bytes, data: bytes, mac: bytes) -> bool:
    """True if ``mac`` is the tag of ``data`` under ``key`` (constant-time comparison)."""
    return hmac.compare_digest(tag(key, data), mac)
