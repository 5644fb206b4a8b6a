"""The robot I/O wire protocol (docs/protocol.md): layout, round trips, and rejection of bad datagrams."""
import hashlib
import hmac
import math
import struct
import zlib

import pytest
from hypothesis import given, settings, strategies as st

from ckc_fmu.hardware import auth, protocol as P
from ckc_fmu.core.params import REPORT


def test_header_layout_matches_the_documented_offsets():
    data = P.encode_command(0x01020304, 0x0A0B0C0D, 1.5, 7, 1e-3, 2.0, -3.0)
    # documented: magic 0..4, version 4, type 5, flags 6..8, session 8..12, seq 12..16, stamp 16..24,
    # auth 24 (+ 3 pad), COMMAND payload k (u64), h, F1, F2 (f64, big endian), then the CRC-32 of
    # everything before it
    assert data[0:4] == b"CKCR"
    assert data[4] == 3 and data[5] == 3 and data[6:8] == b"\x00\x00"
    assert data[8:12] == bytes([1, 2, 3, 4]) and data[12:16] == bytes([10, 11, 12, 13])
    assert data[16:24] == bytes.fromhex("3ff8000000000000")          # 1.5 as IEEE-754 big endian
    assert data[24:28] == b"\x00\x00\x00\x00"                          # auth 0: CRC-32 trailer
    assert data[28:36] == (7).to_bytes(8, "big")
    assert data[36:44] == bytes.fromhex("3f50624dd2f1a9fc")          # 1e-3
    assert data[44:52] == bytes.fromhex("4000000000000000")          # 2.0
    assert data[52:60] == bytes.fromhex("c008000000000000")          # -3.0
    assert len(data) == 64
    assert int.from_bytes(data[60:64], "big") == zlib.crc32(data[:60])


def test_authenticated_trailer_is_the_truncated_hmac_sha256():
    key = b"0123456789abcdef0123456789abcdef"
    data = P.encode_command(1, 2, 0.0, 3, 1e-3, 0.0, 0.0, key=key)
    assert data[24] == P.AUTH_HMAC and len(data) == 60 + 16
    assert data[-16:] == hmac.new(key, data[:-16], hashlib.sha256).digest()[:16]
    # RFC 4231 test case 2 fixes the primitive the tag is cut from
    assert hmac.new(b"Jefe", b"what do ya want for nothing?", hashlib.sha256).hexdigest() == \
        "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
    head, msg = P.decode(data, key)
    assert head.auth == P.AUTH_HMAC and msg == P.Command(3, 1e-3, 0.0, 0.0)


def test_authentication_failures_are_auth_errors_naming_what_carried():
    key, other = b"k" * 32, b"j" * 32
    signed = P.encode_bye(5, 6, 0.0, key=key)
    with pytest.raises(P.AuthError, match="mismatch"):
        P.decode(signed, other)
    with pytest.raises(P.AuthError, match="no key") as e:
        P.decode(signed)
    assert e.value.carried == P.AUTH_HMAC and e.value.header.seq == 6
    with pytest.raises(P.AuthError, match="requires a key") as e:
        P.decode(P.encode_bye(5, 6, 0.0), key)
    assert e.value.carried == P.AUTH_NONE
    for i in range(len(signed)):                                     # every byte is covered
        bad = bytearray(signed)
        bad[i] ^= 0x01
        with pytest.raises(P.ProtocolError):
            P.decode(bytes(bad), key)


def test_session_keys_differ_per_nonce_and_session():
    key = b"k" * 32
    a = auth.session_key(key, b"a" * 16, b"b" * 16, 7)
    assert a == hmac.new(key, b"ckc-fmu/3 session" + b"a" * 16 + b"b" * 16 + bytes([0, 0, 0, 7]),
                         hashlib.sha256).digest()
    assert len({a, auth.session_key(key, b"a" * 16, b"c" * 16, 7), auth.session_key(key, b"a" * 16, b"b" * 16, 8),
                auth.session_key(b"j" * 32, b"a" * 16, b"b" * 16, 7)}) == 4


def test_crc32_is_the_standard_one():
    # the CRC-32 check value of the ASCII digits 1..9 (IEEE 802.3 polynomial)
    assert zlib.crc32(b"123456789") == 0xCBF43926


def test_round_trips_preserve_every_field_exactly():
    head, msg = P.decode(P.encode_hello(9, 2.25, P.REALTIME, 1e-3, 0.5, reset=False))
    assert (head.type, head.seq, head.session, head.stamp) == (P.MsgType.HELLO, 9, 0, 2.25)
    assert msg == P.Hello(P.REALTIME, False, 1e-3, 0.5)
    head, msg = P.decode(P.encode_hello(9, 2.25, P.LOCKSTEP, 1e-3, nonce=b"n" * 16))
    assert msg.nonce == b"n" * 16

    robot = tuple(float(getattr(REPORT, n)) for n in P.ROBOT_FIELDS)
    w = P.Welcome(P.LOCKSTEP, True, 1000.0, 1.0, 1e-3, robot, "emulator/ideal",
                  (0.0, 0.838, 0.859, 0.0, 0.0, 0.3443229308005427, -0.7639932717798794))
    head, msg = P.decode(P.encode_welcome(77, 9, 0.0, P.Flag.REALTIME, w))
    assert msg == w and head.session == 77 and head.flags == P.Flag.REALTIME
    w2 = P.Welcome(*(getattr(w, f) for f in ("mode", "lockstep_ok", "sample_rate", "watchdog", "max_step", "robot",
                                             "backend", "sample")), (100.0, 0.71, 1.09, 0.25), b"c" * 16, b"s" * 16)
    assert P.decode(P.encode_welcome(77, 9, 0.0, 0, w2, key=b"k" * 16), b"k" * 16)[1] == w2

    s = P.Sample(12, 0.013, 0.8381234567891234, 0.859, -1e-300, 3.0e5, 0.34, -0.76, -5.567, math.pi,
                 (1, 2, 3, 4, 5, 6, 7, 8), (P.Stop.SPEED, 2, -0.31, 0.25))
    head, msg = P.decode(P.encode_sample(77, 10, 0.013, P.Flag.WATCHDOG | P.Flag.DUPLICATE, s))
    assert msg == s and head.flags & P.Flag.WATCHDOG and head.flags & P.Flag.DUPLICATE

    head, msg = P.decode(P.encode_error(77, 11, 0.0, P.Flag.FAULT, P.ErrorCode.FAULT, "end stop: l1 = 1.1 m"))
    assert msg == P.Error(P.ErrorCode.FAULT, "end stop: l1 = 1.1 m")
    head, msg = P.decode(P.encode_bye(77, 12, 0.0))
    assert isinstance(msg, P.Bye) and head.seq == 12

    head, msg = P.decode(P.encode_challenge(78, 13, 0.5, b"c" * 16, b"s" * 16, key=b"k" * 16), b"k" * 16)
    assert (head.type, head.session, head.seq) == (P.MsgType.CHALLENGE, 78, 13)
    assert msg == P.Challenge(b"c" * 16, b"s" * 16)
    data = P.encode_confirm(78, 14, 0.0, b"s" * 16)
    assert len(data) == 28 + 16 + 4 and data[28:44] == b"s" * 16             # documented: server_nonce 16 bytes
    assert P.decode(data)[1] == P.Confirm(b"s" * 16)


def test_every_single_byte_corruption_is_detected():
    data = P.encode_command(5, 6, 0.5, 3, 1e-3, -5.5, -4.5)
    for i in range(len(data)):
        bad = bytearray(data)
        bad[i] ^= 0x5A
        with pytest.raises(P.ProtocolError):
            P.decode(bytes(bad))


@pytest.mark.parametrize("mutate, reason", [
    (lambda d: d[:10], "shorter"),
    (lambda d: d + b"\0" * 2000, "exceeds"),
    (lambda d: b"XXXX" + d[4:], "magic"),
    (lambda d: P._frame(P.MsgType.COMMAND, 0, 1, 1, 0.0, b"\0" * 8), "payload"),
    (lambda d: P._frame(99, 0, 1, 1, 0.0, b""), "unknown message type"),
])
def test_malformed_datagrams_are_named(mutate, reason):
    data = P.encode_command(1, 1, 0.0, 0, 1e-3, 0.0, 0.0)
    with pytest.raises(P.ProtocolError, match=reason):
        P.decode(mutate(data))


def test_other_protocol_version_is_refused():
    for version in (1, 2, 4):
        head = struct.pack("!4sBBHIId", b"CKCR", version, P.MsgType.BYE, 0, 1, 1, 0.0)
        data = head + struct.pack("!I", zlib.crc32(head))
        with pytest.raises(P.VersionError, match=f"version {version}") as e:
            P.decode(data)
        assert e.value.version == version


def test_the_version_error_for_version_2_clients_has_version_2_layout():
    key = b"k" * 16
    for k in (None, key):
        data = P.encode_legacy_error(41, P.ErrorCode.UNSUPPORTED, "speak 3", version=2, key=k)
        assert struct.unpack_from("!4sBBHIIdB", data) == (b"CKCR", 2, P.MsgType.ERROR, 0, 0, 41, 0.0,
                                                          P.AUTH_NONE if k is None else P.AUTH_HMAC)
        assert struct.unpack_from("!HH", data, 28) == (P.ErrorCode.UNSUPPORTED, 7) and data[32:39] == b"speak 3"
        if k is None:
            assert int.from_bytes(data[-4:], "big") == zlib.crc32(data[:-4])
        else:
            assert data[-16:] == hmac.new(key, data[:-16], hashlib.sha256).digest()[:16]


def test_the_version_error_for_old_clients_has_version_1_layout():
    data = P.encode_legacy_error(41, P.ErrorCode.UNSUPPORTED, "speak 2")
    head = struct.unpack_from("!4sBBHIId", data)
    assert head == (b"CKCR", 1, P.MsgType.ERROR, 0, 0, 41, 0.0)
    assert struct.unpack_from("!HH", data, 24) == (P.ErrorCode.UNSUPPORTED, 7) and data[28:35] == b"speak 2"
    assert int.from_bytes(data[-4:], "big") == zlib.crc32(data[:-4])


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_random_bytes_never_raise_anything_but_protocol_error(data):
    for key in (None, b"k" * 16):
        try:
            P.decode(data, key)
        except P.ProtocolError:
            pass


def test_mode_names():
    assert P.mode_code("lockstep") == P.LOCKSTEP and P.mode_code("Real-Time") == P.REALTIME
    with pytest.raises(P.ProtocolError, match="timing mode"):
        P.mode_code("sometimes")
