"""Fuzzing the robot I/O server (loopback only, bounded): tens of thousands of random, truncated,
bit-flipped, forged and replayed datagrams against a keyed server with a live session, then an
authenticated session. The server stays alive, accounts for every datagram in its counters, and
none of them applies a force or disturbs the robot."""
import random
import socket
import time

from ckc_fmu.hardware import auth, protocol as P
from ckc_fmu.hardware.emulator import Emulator, make_emulator
from ckc_fmu.hardware.server import VERDICTS
from test_hardware_server import client, run_steps, serving

KEY = b"fuzzing-key-0123456789abcdef0123"
N_FUZZ = 24_000
BURST = 48
FORCES = lambda k: (-5.0 - 1e-3 * k, -4.0 + 1e-3 * k)


class Recorder(Emulator):
    """The ideal emulator, keeping every force write."""

    def __init__(self):
        emu = make_emulator("ideal")
        super().__init__(emu.model, "emulator/ideal")
        self.writes = []

    def write(self, f1, f2):
        super().write(f1, f2)
        self.writes.append((f1, f2))


def recorded_session(srv):
    """A complete earlier session (HELLO, commands, BYE) captured as an eavesdropper would."""
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(30.0)
        s.connect(("127.0.0.1", srv.address[1]))
        nonce = b"\x07" * 16
        out.append(P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3, nonce=nonce, key=KEY))
        s.send(out[-1])
        head, ch = P.decode(s.recv(2048), KEY)
        skey = auth.session_key(KEY, nonce, ch.server_nonce, head.session)
        out.append(P.encode_confirm(head.session, 2, 0.0, ch.server_nonce, key=skey))
        s.send(out[-1])
        s.recv(2048)
        for k in range(3):
            out.append(P.encode_command(head.session, 3 + k, 0.0, k, 1e-3, 60.0, 60.0, key=skey))
            s.send(out[-1])
            s.recv(2048)
        out.append(P.encode_bye(head.session, 9, 0.0, key=skey))
        s.send(out[-1])
        s.recv(2048)
    return out


def mutate(rng, c, old, live_seq):
    """One hostile datagram and the socket role that sends it ('peer' = spoofing the client's address)."""
    sid, skey = c.session, c.session_key
    kind = rng.randrange(7)
    if kind == 0:                                                           # random bytes, any length
        return "stranger", rng.randbytes(rng.randrange(0, 1100))
    valid = P.encode_command(sid, live_seq + rng.randrange(1, 1000), 0.0, rng.randrange(0, 50), 1e-3,
                             rng.uniform(-500, 500), rng.uniform(-500, 500), key=skey)
    if kind == 1:                                                           # truncated
        return "stranger", valid[:rng.randrange(len(valid))]
    if kind == 2:                                                           # 1..3 distinct bit flips
        bad = bytearray(valid)
        for bit in rng.sample(range(8 * len(bad)), rng.randrange(1, 4)):
            bad[bit // 8] ^= 1 << (bit % 8)
        return rng.choice(("stranger", "peer")), bytes(bad)
    if kind == 3:                                                           # forged: CRC or another key
        return "peer", P.encode_command(sid, live_seq + 5, 0.0, 5, 1e-3, 90.0, 90.0,
                                        key=rng.choice((None, b"x" * 32)))
    if kind == 4:                                                           # an earlier session, replayed
        return rng.choice(("stranger", "peer")), rng.choice(old)
    if kind == 5:                                                           # this session's old seqs, replayed
        seq = rng.randrange(1, live_seq + 1)
        return "peer", P.encode_command(sid, seq, 0.0, rng.randrange(0, 5), 1e-3, 80.0, 80.0, key=skey)
    hello = P.encode_hello(rng.randrange(1, 2 ** 32), 0.0, P.LOCKSTEP, 1e-3, nonce=rng.randbytes(16),
                           key=rng.choice((None, b"y" * 32)))             # HELLOs that do not authenticate
    return "stranger", hello


def wait_received(srv, target, limit=60.0):
    """Wait (bounded) until the server has read and judged ``target`` datagrams in all."""
    end = time.monotonic() + limit
    judged = lambda: sum(srv.counters[n] for n in VERDICTS)
    while (srv.counters["received"] < target or judged() < target) and time.monotonic() < end:
        time.sleep(2e-4)
    assert srv.counters["received"] == judged() == target, "the server lost datagrams (or is stuck)"


def test_fuzzing_never_applies_a_force_and_every_datagram_is_accounted_for():
    rng = random.Random(20261216)
    emu = Recorder()
    with serving(emu, key=KEY, watchdog=60.0) as srv:
        old = recorded_session(srv)
        with client(srv, key=KEY) as c:
            before = run_steps(c, 20, forces=FORCES)
            wait_received(srv, srv.counters["received"])
            writes, counts = len(emu.writes), dict(srv.counters)
            sent = {"peer": 0, "stranger": 0}
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
                stranger.bind(("127.0.0.1", 0))
                stranger.setblocking(False)
                for burst in range(N_FUZZ // BURST):
                    for _ in range(BURST):
                        role, data = mutate(rng, c, old, c._seq)
                        if role == "stranger":
                            stranger.sendto(data, ("127.0.0.1", srv.address[1]))
                        else:
                            c.sock.send(data)
                        sent[role] += 1
                    wait_received(srv, counts["received"] + (burst + 1) * BURST)
            fuzz = {n: srv.counters[n] - counts[n] for n in VERDICTS + ("received", "commands", "sessions")}
            assert len(emu.writes) == writes and (emu.f1, emu.f2) == FORCES(19)   # no force from any of them
            assert fuzz["received"] == N_FUZZ == sum(fuzz[n] for n in VERDICTS)
            assert fuzz["accepted"] == fuzz["commands"] == fuzz["sessions"] == 0
            assert fuzz["replayed"] > 0 and fuzz["unauthenticated"] > 0 and fuzz["malformed"] > 0
            assert fuzz["foreign"] > 0
            after = [c.exchange(k, 1e-3, *FORCES(k)) for k in range(20, 40)]  # the session goes on
            assert after[-1].counter("replayed") == srv.counters["replayed"]
        with client(srv, key=KEY) as c2:                                    # and a new session works
            fresh = run_steps(c2, 40, forces=FORCES)
    with serving(key=KEY) as ref_srv, client(ref_srv, key=KEY) as ref:
        reference = run_steps(ref, 40, forces=FORCES)
    state = lambda s: (s.k, s.t, s.l1, s.l2, s.l1_dot, s.l2_dot, s.x, s.y, s.f1, s.f2)
    assert [state(s) for s in before + after] == [state(s) for s in reference]   # the robot was undisturbed
    assert [state(s) for s in fresh] == [state(s) for s in reference]
