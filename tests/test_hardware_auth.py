"""Authentication and replay protection of the robot link (docs/protocol.md, threat model).

Loopback only; every wait is bounded by the client's retry policy or a socket time-out."""
import hashlib
import hmac
import json
import os
import socket
import struct
import sys
import threading
import zlib

import numpy as np
import pytest

from conftest import ROOT, run_cli
from ckc_fmu.hardware import auth, protocol as P
from ckc_fmu.hardware.client import AuthenticationFailed, LinkError, RobotClient
from ckc_fmu.hardware.emulator import make_emulator
from ckc_fmu.hardware.config import ServerConfig
from test_hardware_server import _raw, client, handshake, run_steps, serving, wait_for

KEY = b"a-test-key-of-32-bytes-0123456789"
OTHER = b"another-key-of-32-bytes-98765432"


def raw_socket(srv):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.settimeout(30.0)                  # a reply is awaited generously; silence is checked with silent()
    s.connect(("127.0.0.1", srv.address[1]))
    return s


def silent(sock, srv=None, judged=0) -> bool:
    """True if nothing has come back once the server judged ``judged`` datagrams in all (then within
    the socket's time-out): a reply is sent before its datagram is counted, so none can be under way."""
    if srv is not None:
        from ckc_fmu.hardware.server import VERDICTS
        wait_for(lambda: sum(srv.counters[n] for n in VERDICTS) >= judged, what="the server judging the datagrams")
    try:
        sock.recv(2048)
    except socket.timeout:
        return True
    return False


def judged(srv):
    from ckc_fmu.hardware.server import VERDICTS
    return sum(srv.counters[n] for n in VERDICTS)


def test_authenticated_lockstep_is_bit_identical_to_the_unauthenticated_link():
    forces = lambda k: (-5.0 - 1e-3 * k, -4.0 + 2e-3 * k)
    with serving() as srv, client(srv) as c:
        plain = run_steps(c, 300, forces=forces)
    with serving(key=KEY) as srv, client(srv, key=KEY) as c:
        signed = run_steps(c, 300, forces=forces)
        assert c.stats()["unauthenticated_replies"] == 0 and srv.counters["unauthenticated"] == 0
    assert [s[:10] for s in (tuple(vars(x).values()) for x in signed)] == \
        [s[:10] for s in (tuple(vars(x).values()) for x in plain)]


def test_authenticated_run_of_line_hardware_reproduces_line_bit_for_bit(tmp_path):
    key = tmp_path / "robot.key"
    key.write_text(KEY.hex() + "\n")
    common = ("--stop", "0.5", "--no-plots", "--quiet")
    sim = run_cli("run", str(ROOT / "scenarios" / "line.toml"), "--out", str(tmp_path / "sim"), *common, timeout=120)
    key.chmod(0o600)
    # the key is named once: the server --with-server starts takes the one the HardwarePlant names
    hw = run_cli("run", str(ROOT / "scenarios" / "line_hardware.toml"), "--with-server",
                 "--set", f"plant.key_file={key}", "--out", str(tmp_path / "hw"), *common, timeout=120)
    assert sim.returncode == 0 and hw.returncode == 0, hw.stderr
    a = np.loadtxt(tmp_path / "sim" / "results.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "hw" / "results.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape == (501, 15) and np.array_equal(a, b)
    server = json.loads((tmp_path / "hw" / "metrics.json").read_text())["robot_server"]
    assert server["authenticated"] is True and server["unauthenticated"] == 0 and server["sessions"] == 1


class Plant:
    def __init__(self, name, key_file=""):
        self.name, self.key_file = name, key_file

    def parameter(self, name, default=None):
        return self.key_file if name == "key_file" else default


def test_one_key_setting_serves_the_with_server_server_and_the_hardware_plants(tmp_path):
    from ckc_fmu.core.errors import InputError
    from ckc_fmu.hardware.launch import key_settings
    k, other = tmp_path / "k.key", tmp_path / "other.key"
    k.write_bytes(KEY)
    other.write_bytes(OTHER)
    assert key_settings([Plant("plant")], ()) == ((), ())                                   # no key anywhere
    assert key_settings([Plant("plant", str(k))], ("--drop-rate=0.1",)) == ((), ("--key-file", str(k)))
    for args in ((f"--key-file={k}",), ("--key-file", str(k)), (f"--key={k}",)):         # argparse's forms
        assert key_settings([Plant("a"), Plant("b")], args) == ((("a", "key_file", str(k)),
                                                                 ("b", "key_file", str(k))), ())
    # one plant names it: the server and the other plant take it
    assert key_settings([Plant("a", str(k)), Plant("b")], ()) == ((("b", "key_file", str(k)),), ("--key-file", str(k)))
    # both sides name one: each keeps its own (a wrong key is a test of the link)
    assert key_settings([Plant("a", str(other))], (f"--key-file={k}",)) == ((), ())
    with pytest.raises(InputError, match=r"different key files \(a.key_file = .*, b.key_file = .*\)"):
        key_settings([Plant("a", str(k)), Plant("b", str(other))], ())
    (tmp_path / "short.key").write_text("tooshort\n")
    with pytest.raises(InputError, match=r"--with-server: a.key_file: key file .*short.key: a key needs at least 16"):
        key_settings([Plant("a", str(tmp_path / "short.key"))], ())
    with pytest.raises(InputError, match=r"--server-arg=--key-file: key file .*missing.key: cannot read it"):
        key_settings([Plant("a")], (f"--key-file={tmp_path / 'missing.key'}",))


def test_wrong_key_fails_the_handshake_saying_authentication_failed():
    with serving(key=KEY) as srv:
        with pytest.raises(AuthenticationFailed, match="authentication failed.*keys differ"):
            client(srv, key=OTHER, key_name="key file other.key", timeout=5.0).connect()
        # the server answers before it counts: wait for the count, never a fixed time
        wait_for(lambda: srv.counters["unauthenticated"] == 1, what="the server counting the HELLO")
        assert srv.counters["sessions"] == 0 and srv.counters["challenges"] == 0


def test_no_key_against_a_keyed_server_and_a_key_against_a_keyless_one():
    with serving(key=KEY) as srv:
        with pytest.raises(AuthenticationFailed, match="requires a key and this client has none"):
            client(srv, timeout=5.0).connect()
    with serving() as srv:
        with pytest.raises(AuthenticationFailed, match="server has no key"):
            client(srv, key=KEY, timeout=5.0).connect()
        wait_for(lambda: srv.counters["unauthenticated"] == 1, what="the server counting the HELLO")
        assert srv.counters["sessions"] == 0


def test_wrong_key_through_ckc_fmu_run_exits_1_saying_authentication_failed(tmp_path):
    (tmp_path / "server.key").write_bytes(KEY)
    (tmp_path / "client.key").write_bytes(OTHER)
    r = run_cli("run", str(ROOT / "scenarios" / "line_hardware.toml"), "--with-server",
                f"--server-arg=--key-file={tmp_path / 'server.key'}", "--set",
                f"plant.key_file={tmp_path / 'client.key'}", "--stop", "0.1", "--out", str(tmp_path / "o"),
                "--no-plots", "--quiet", timeout=120)
    assert r.returncode == 1 and "authentication failed" in r.stderr and "Traceback" not in r.stderr


def test_replayed_and_forged_commands_are_dropped_counted_and_change_nothing():
    emu = make_emulator("ideal")
    with serving(emu, key=KEY) as srv, client(srv, key=KEY) as c:
        run_steps(c, 5)
        c._seq += 1
        replay = P.encode_command(c.session, c._seq, 0.0, 5, 1e-3, -5.0, -4.0, key=c.session_key)
        head, s = _raw(c, replay)                                          # step 5, as the client sends it
        assert s.k == 5 and (emu.f1, emu.f2) == (-5.0, -4.0)
        c.sock.settimeout(0.3)
        n = judged(srv)
        for _ in range(3):
            c.sock.send(replay)                                           # the very datagram again
        assert silent(c.sock, srv, n + 3)
        forged = P.encode_command(c.session, c._seq + 100, 0.0, 6, 1e-3, 90.0, 90.0, key=OTHER)
        plain = P.encode_command(c.session, c._seq + 101, 0.0, 6, 1e-3, 90.0, 90.0)
        flipped = bytearray(P.encode_command(c.session, c._seq + 102, 0.0, 6, 1e-3, 90.0, 90.0, key=c.session_key))
        flipped[45] ^= 0x40                                                # one bit of F1
        for data in (forged, plain, bytes(flipped)):
            c.sock.send(data)
        assert silent(c.sock, srv, n + 6) and (emu.f1, emu.f2) == (-5.0, -4.0)   # no force, no answer
        s = c.exchange(6, 1e-3, -5.5, -4.5)
        assert s.counter("replayed") == 3 and s.counter("unauthenticated") == 3
        assert (s.f1, s.f2) == (-5.5, -4.5) and s.counter("stale") == 0


def test_reordered_command_is_refused_as_a_replay():
    with serving(key=KEY) as srv, client(srv, key=KEY) as c:
        run_steps(c, 3)
        sid, key, seq = c.session, c.session_key, c._seq
        early = P.encode_command(sid, seq + 1, 0.0, 3, 1e-3, 1.0, 1.0, key=key)
        head, s = _raw(c, P.encode_command(sid, seq + 2, 0.0, 3, 1e-3, 0.0, 0.0, key=key))
        assert s.k == 3 and (s.f1, s.f2) == (0.0, 0.0)
        c.sock.settimeout(0.3)
        n = judged(srv)
        c.sock.send(early)                                                 # the older seq arrives after
        assert silent(c.sock, srv, n + 1) and srv.counters["replayed"] == 1


def test_a_recorded_hello_cannot_open_a_session_again():
    with serving(key=KEY) as srv, raw_socket(srv) as s:
        s.settimeout(30.0)
        hello = P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3, nonce=b"n" * 16, key=KEY)
        head, w, skey = handshake(s, KEY, nonce=b"n" * 16)
        assert w.client_nonce == b"n" * 16
        s.send(P.encode_command(head.session, 3, 0.0, 0, 1e-3, 0.0, 0.0, key=skey))
        assert P.decode(s.recv(2048), skey)[1].k == 0
        s.settimeout(0.3)
        n = judged(srv)
        s.send(hello)                                                      # replayed after the session started
        assert silent(s, srv, n + 1) and srv.counters["replayed"] == 1 and srv.counters["sessions"] == 1


def test_a_challenge_is_answered_only_by_the_key_holder():
    with serving(key=KEY) as srv, raw_socket(srv) as s:
        s.settimeout(30.0)
        s.send(P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3, nonce=b"e" * 16, key=KEY))   # a recorded HELLO
        head, ch = P.decode(s.recv(2048), KEY)
        assert head.type == P.MsgType.CHALLENGE and srv.session is None
        guesses = [P.encode_confirm(head.session, 2, 0.0, ch.server_nonce, key=k)      # without the session key
                   for k in (None, OTHER, KEY, auth.session_key(OTHER, b"e" * 16, ch.server_nonce, head.session))]
        n = judged(srv)
        for data in guesses:
            s.send(data)
        s.settimeout(0.3)
        assert silent(s, srv, n + len(guesses)) and srv.counters["unauthenticated"] == len(guesses)
        assert srv.session is None and srv.counters["sessions"] == 0
        with client(srv, key=KEY) as c:                                    # the robot was never held
            assert run_steps(c, 2)[-1].k == 1


def test_a_version_2_client_gets_a_version_error_it_can_read():
    for key in (None, KEY):
        with serving(key=key) as srv, raw_socket(srv) as s:
            s.settimeout(30.0)
            head = struct.pack("!4sBBHIIdB3x", b"CKCR", 2, P.MsgType.HELLO, 0, 0, 7, 0.0,
                               P.AUTH_NONE if key is None else P.AUTH_HMAC)
            body = head + struct.pack("!BB2xdd16s", 0, 1, 1e-3, 0.0, b"v" * 16)
            s.send(body + (struct.pack("!I", zlib.crc32(body)) if key is None else auth.tag(key, body)))
            data = s.recv(2048)
            assert struct.unpack_from("!4sBBHIIdB", data)[:6] == (b"CKCR", 2, P.MsgType.ERROR, 0, 0, 7)
            if key is None:
                assert int.from_bytes(data[-4:], "big") == zlib.crc32(data[:-4])
            else:
                assert data[-16:] == hmac.new(key, data[:-16], hashlib.sha256).digest()[:16]
            code, n = struct.unpack_from("!HH", data, 28)
            assert code == P.ErrorCode.UNSUPPORTED
            assert b"robot server speaks protocol version 3, this client version 2" in data[32:32 + n]
            assert srv.counters["sessions"] == srv.counters["challenges"] == 0


def test_an_old_client_gets_a_version_error_it_can_read():
    with serving() as srv, raw_socket(srv) as s:
        v1 = struct.pack("!4sBBHIId", b"CKCR", 1, P.MsgType.HELLO, 0, 0, 9, 0.0) + struct.pack("!BB2xdd", 0, 1,
                                                                                                1e-3, 0.0)
        s.send(v1 + struct.pack("!I", zlib.crc32(v1)))
        data = s.recv(2048)
    magic, version, mtype, _, _, seq, _ = struct.unpack_from("!4sBBHIId", data)
    assert (magic, version, mtype, seq) == (b"CKCR", 1, P.MsgType.ERROR, 9)
    assert int.from_bytes(data[-4:], "big") == zlib.crc32(data[:-4])       # a valid version-1 datagram
    code, n = struct.unpack_from("!HH", data, 24)
    assert code == P.ErrorCode.UNSUPPORTED and b"protocol version 3, this client version 1" in data[28:28 + n]


def test_a_newer_server_is_named_by_its_version():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        fake.settimeout(30.0)
        c = RobotClient("127.0.0.1", fake.getsockname()[1], timeout=30.0, retries=0)
        th = threading.Thread(target=lambda: _answer_as_version_4(fake), daemon=True)
        th.start()
        with pytest.raises(LinkError, match="protocol version 4, this client version 3"):
            c.connect()
        th.join(5.0)
        c.close()


def _answer_as_version_4(sock):
    data, addr = sock.recvfrom(2048)
    seq = P.peek(data).seq
    head = struct.pack("!4sBBHIIdB3x", b"CKCR", 4, P.MsgType.CHALLENGE, 0, 1, seq, 0.0, 0)
    sock.sendto(head + struct.pack("!I", zlib.crc32(head)), addr)


def test_non_loopback_bind_without_a_key_is_bad_input(cli, tmp_path):
    with pytest.raises(ValueError, match="only loopback"):
        ServerConfig(host="0.0.0.0", port=0)
    r = cli("robot-server", "--host", "0.0.0.0", "--port", "0", "--duration", "0.1", timeout=30)
    assert r.returncode == 2 and "--host 0.0.0.0" in r.stderr and "--key-file" in r.stderr
    assert "Traceback" not in r.stderr
    (tmp_path / "short.key").write_text("tooshort\n")
    r = cli("robot-server", "--port", "0", "--duration", "0.1", "--key-file", str(tmp_path / "short.key"), timeout=30)
    assert r.returncode == 2 and "at least 16 bytes" in r.stderr


def test_key_file_is_its_bytes_without_trailing_white_space(tmp_path):
    (tmp_path / "k").write_bytes(b"0123456789abcdef0123\r\n")
    assert auth.load_key(str(tmp_path / "k")) == b"0123456789abcdef0123"
    with pytest.raises(auth.KeyFileError, match="cannot read"):
        auth.load_key(str(tmp_path / "missing"))


# ------------------------------------------------------------------------------------------
# key files: regular files only, never blocking, bounded, warned about when others may read them

def _load_in_a_thread(path, **kw):
    """load_key(path) in a daemon thread: (finished within 30 s, its result or exception)."""
    out = []

    def run():
        try:
            out.append(auth.load_key(path, **kw))
        except Exception as exc:
            out.append(exc)
    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(30.0)
    return not th.is_alive(), (out[0] if out else None)


def test_a_fifo_as_key_file_is_refused_at_once_and_never_blocks(tmp_path):
    fifo = tmp_path / "robot.key"
    os.mkfifo(fifo)
    finished, result = _load_in_a_thread(str(fifo))
    assert finished, "load_key blocked on a FIFO"
    assert isinstance(result, auth.KeyFileError) and "is a FIFO, not a regular file" in str(result)
    assert str(fifo) in str(result)
    finished, result = _load_in_a_thread(str(tmp_path))
    assert finished and isinstance(result, auth.KeyFileError) and "is a directory" in str(result)
    finished, result = _load_in_a_thread("/dev/zero")
    assert finished and isinstance(result, auth.KeyFileError) and "character device" in str(result)


def test_a_fifo_key_file_is_bad_input_for_the_server_and_an_error_for_the_fmu(cli, tmp_path, built_fmus):
    from fmu_driver import FmuFailure, Instance
    fifo = tmp_path / "robot.key"
    os.mkfifo(fifo)
    r = cli("robot-server", "--port", "0", "--duration", "0.1", "--key-file", str(fifo), timeout=60)
    assert r.returncode == 2 and f"--key-file: key file {fifo}: is a FIFO" in r.stderr
    assert "Traceback" not in r.stderr
    done = []

    def instantiate():
        try:
            with Instance(built_fmus["HardwarePlant"], "plant", port=50870, key_file=str(fifo)):
                done.append("initialized")
        except FmuFailure as exc:
            done.append(exc)
    th = threading.Thread(target=instantiate, daemon=True)
    th.start()
    th.join(60.0)
    assert not th.is_alive(), "the HardwarePlant blocked on a FIFO key file"
    failure = done[0]   # the initialization fails, and says so in its status (fmi2Error), naming the file
    assert isinstance(failure, FmuFailure) and failure.function == "fmi2ExitInitializationMode", failure
    assert failure.status == 3 and any("is a FIFO, not a regular file" in m for m in failure.messages)


def test_a_key_file_larger_than_a_key_file_holds_is_refused(tmp_path):
    big = tmp_path / "big.key"
    big.write_bytes(b"k" * 5000)
    big.chmod(0o600)
    with pytest.raises(auth.KeyFileError, match="5000 bytes is more than a key file holds"):
        auth.load_key(str(big))
    ok = tmp_path / "ok.key"
    ok.write_bytes(b"k" * 4096)
    ok.chmod(0o600)
    assert auth.load_key(str(ok)) == b"k" * 4096


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX modes")
def test_a_key_file_others_may_read_is_used_with_a_warning_naming_it_and_its_mode(cli, tmp_path):
    key = tmp_path / "robot.key"
    key.write_text(KEY.hex() + "\n")
    warnings = []
    for mode, who in ((0o644, "group and others"), (0o640, "group"), (0o604, "others"), (0o660, "group")):
        key.chmod(mode)
        warnings.clear()
        assert auth.load_key(str(key), warn=warnings.append) == KEY.hex().encode()
        assert len(warnings) == 1 and f"key file {key} has mode {mode:04o}: {who} may access it" in warnings[0]
        assert f"chmod 600 {key}" in warnings[0]
    key.chmod(0o600)
    warnings.clear()
    auth.load_key(str(key), warn=warnings.append)
    assert warnings == []
    key.chmod(0o644)
    r = cli("robot-server", "--port", "0", "--duration", "0.1", "--key-file", str(key), timeout=60)
    assert r.returncode == 0 and r.stderr.count(f"robot-server: warning: key file {key} has mode 0644") == 1
    key.chmod(0o600)
    r = cli("robot-server", "--port", "0", "--duration", "0.1", "--key-file", str(key), timeout=60)
    assert r.returncode == 0 and "warning" not in r.stderr
