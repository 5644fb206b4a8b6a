"""The hardware-backed plant: robot I/O protocol, server, driver interface and emulator.

Modules (``docs/protocol.md`` documents the wire format and the policies):

* :mod:`.protocol` -- the versioned binary UDP datagrams (stdlib ``struct`` only);
* :mod:`.client` -- the FMU side: handshake, request/response, time-out and retry policy;
* :mod:`.driver` -- the interface a data-acquisition driver implements;
* :mod:`.emulator` -- the emulator backend (profiles ``ideal`` and ``lab``);
* :mod:`.server` -- the robot I/O server (lock-step and real-time modes, watchdog);
* :mod:`.launch` -- start and stop a local emulator server for one run.

:mod:`.protocol` and :mod:`.client` import only the standard library and each other
(relative imports), so the HardwarePlant FMU can vendor them. This ``__init__`` imports
nothing for the same reason.
"""
