"""The hardware-backed plant: robot I/O protocol, server, driver interface and emulator.

Modules (``docs/protocol.md`` documents the wire format and the policies):

* :mod:`.protocol` -- the versioned binary UDP datagrams (stdlib ``struct`` only);
* :mod:`.auth` -- the pre-shared key file, nonces, session keys and datagram tags;
* :mod:`.client` -- the FMU side: handshake, request/response, time-out and retry policy;
* :mod:`.driver` -- the interface a data-acquisition driver implements (``DriverFault``);
* :mod:`.emulator` -- the emulator backend (profiles ``ideal`` and ``lab``);
* :mod:`.envelope` -- the server's safety envelope (force saturation, stroke and speed limits);
* :mod:`.config` -- the server's settings (``ServerConfig``, checked when made; loopback only without a key);
* :mod:`.handshake` -- the server's handshakes (HELLO, CHALLENGE, CONFIRM; pending ones hold nothing);
* :mod:`.session` -- a client's open session and its latched states (watchdog, fault, stop);
* :mod:`.refusals` -- the server's rate-limited log of refused datagrams;
* :mod:`.server` -- the robot I/O server (``RobotServer``: the datagram loop, lock-step and
  real-time modes, watchdog, faults, counters);
* :mod:`.realtime` -- SCHED_FIFO priority, locked memory and CPU pinning;
* :mod:`.launch` -- start and stop a local emulator server for one run (``run --with-server``,
  one key for both ends).

:mod:`.protocol`, :mod:`.auth` and :mod:`.client` import only the standard library and each
other (relative imports), so the HardwarePlant FMU can vendor them. This ``__init__`` imports
nothing for the same reason.
"""
