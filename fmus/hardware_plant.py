"""HardwarePlant FMU: CkcPlant's ports, backed by a robot I/O server (thin adapter over hardware/client.py).

At fmi2ExitInitializationMode the FMU opens a session with the server at ``host:port``
(handshake: the server's robot parameters, sample rate and watchdog are logged) and
publishes the robot's initial sample. Each fmi2DoStep(t, h) sends the held forces F1, F2
for step k (an integer counter) and publishes the sample the server returns: in
``lockstep`` the state at t + h, in ``realtime`` the latest data-acquisition sample.

The communication step: FMI tells an FMU its step only with the first fmi2DoStep, after the
handshake, so the HELLO announces the step of the FMU's default experiment (its model
description's) as the nominal one; every COMMAND carries its real h, and the server takes
the first one's as the session's. The first step also checks h against the granted
watchdog and the sample rate (a warning in real time, :func:`~ckc_fmu.hardware.protocol.step_notes`).

It never invents values: a time-out after the retry policy (``timeout`` per attempt,
``retries`` extra attempts), a refused or malformed exchange, a server-side fault or a
watchdog trip makes the step fail with an FMI error whose logged message names the
server address; the outputs then read NaN. A safety stop of the server's envelope fails the
step the same way, naming the limit. With ``key_file`` every datagram is authenticated
(HMAC-SHA256); a wrong key fails at initialization with "authentication failed".
fmi2Terminate ends the session (BYE) and logs the link statistics. The FMU cannot save and restore its state (a real robot cannot
be rolled back).
"""
from fmu_glue import TableSlave

from ckc_fmu.hardware.auth import load_key
from ckc_fmu.hardware.client import RobotClient
from ckc_fmu.hardware.protocol import ENVELOPE_FIELDS, ROBOT_FIELDS, step_notes
from ckc_fmu.core.interfaces import HARDWARE_PLANT


class HardwarePlant(TableSlave):
    interface = HARDWARE_PLANT

    def initialize(self):
        v = self.values
        self.client = None
        self.k = 0
        key_file = v["key_file"].strip()
        key = load_key(key_file, warn=lambda text: self.log(f"{self.instance_name}: {text}", self.STATUS_WARNING)) \
            if key_file else None
        nominal_step = type(self).interface.default_experiment[2]
        client = RobotClient(v["host"], v["port"], timeout=v["timeout"], retries=v["retries"], mode=v["timing"],
                             step=nominal_step, watchdog=v["watchdog"], reset=v["reset"], key=key,
                             key_name=f"key file {key_file}", spin=v["spin"])
        w = client.connect()
        self.client = client
        robot = ", ".join(f"{n}={x:g}" for n, x in zip(ROBOT_FIELDS, w.robot))
        envelope = ", ".join(f"{n}={x:g}" for n, x in zip(ENVELOPE_FIELDS, w.envelope))
        self.log(f"{self.instance_name}: session with robot server {client.address} ({w.backend}, "
                 f"{v['timing']}, {'authenticated' if key else 'unauthenticated'}, sample rate "
                 f"{w.sample_rate:g} Hz, watchdog {w.watchdog:g} s, {client.attempts} attempt(s) of "
                 f"{client.timeout:g} s per request); robot: {robot}; safety envelope: {envelope}",
                 self.STATUS_OK)
        for note in client.notes:
            self.log(f"{self.instance_name}: {note}", self.STATUS_WARNING)
        t, l1, l2, v1, v2, x, y = w.sample
        self.out.update(l1=l1, l2=l2, l1_dot=v1, l2_dot=v2, x=x, y=y)

    def step(self, t, h):
        if self.k == 0:
            w = self.client.welcome
            for note in step_notes(w.mode, h, w.sample_rate, w.watchdog):
                self.warn(note)
        s = self.client.exchange(self.k, h, self.values["F1"], self.values["F2"])
        self.k += 1
        self.out.update(l1=s.l1, l2=s.l2, l1_dot=s.l1_dot, l2_dot=s.l2_dot, x=s.x, y=s.y)

    def terminate(self):
        client = getattr(self, "client", None)
        if client is not None:
            st = client.stats()
            self.log(f"{self.instance_name}: robot link {client.address}: {st['requests']} exchanges, "
                     f"{st['retransmissions']} retransmissions, {st['timeouts']} time-outs, "
                     f"{st['stale_replies']} stale, {st['malformed_replies']} malformed and "
                     f"{st['unauthenticated_replies']} unauthenticated replies dropped, "
                     f"round trip mean {1e3 * st['rtt_mean_s']:.3f} ms, max {1e3 * st['rtt_max_s']:.3f} ms",
                     self.STATUS_OK)
            client.close()
            self.client = None
