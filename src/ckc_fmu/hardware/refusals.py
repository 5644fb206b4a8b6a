"""The robot I/O server's log of refused datagrams, rate-limited (:class:`RefusalLog`).

Every refused datagram (malformed, unauthenticated, replayed, foreign; a HELLO refused busy,
unsupported or a bad request) is logged as one warning line per reason and source address per
period: later ones of the same kind are counted into the next line ("k more"), and at most
:data:`REFUSAL_LINES` lines per period are written in all, so that a flood cannot flood the log.
"""
from __future__ import annotations

import logging
import math
from typing import Callable

REFUSAL_LINES = 20          # refusal log lines per refusal period at most, all reasons and sources together


class RefusalLog:
    """Log refused datagrams: one warning line per (reason, source host) per ``period`` [s].

    The first refusal of a kind is logged at once; the later ones within the period are only
    counted, and one line reports their number ("k more") once the period is over (by
    :meth:`flush`, which the server calls on every pass of its loop, or :meth:`close`). At most
    ``lines`` lines per period are written in all, a flood from many (spoofed) sources included:
    the refusals beyond are counted and summed up in one line. Memory is bounded the same way:
    only the kinds logged in the current period are kept.
    """

    def __init__(self, logger: logging.Logger, period: float, clock: Callable[[], float],
                 lines: int = REFUSAL_LINES) -> None:
        self.log, self.period, self.clock, self.lines = logger, float(period), clock, int(lines)
        self._kinds: dict[tuple[str, str], list] = {}   # (reason, host) -> [logged until, refusals since]
        self._window_end = -math.inf                     # the line budget's period
        self._written = 0                                # lines of the budget's period
        self._unlogged = 0                               # refusals beyond the budget
        self._due = math.inf                             # the earliest time a count is to be reported

    def note(self, reason: str, addr) -> None:
        """One datagram from ``addr`` (host, port) refused for ``reason``."""
        now = self.clock()
        host = str(addr[0])
        kind = self._kinds.get((reason, host))
        if kind is not None and now < kind[0]:
            kind[1] += 1
            return
        self._roll(now)
        if self._written >= self.lines:
            self._unlogged += 1
            self._due = min(self._due, self._window_end)
            return
        self._written += 1
        self._kinds[(reason, host)] = [now + self.period, 0]
        self._due = min(self._due, now + self.period)
        self.log.warning("refused a datagram from %s:%s: %s (one line per reason and source per %g s, the rest "
                         "counted)", host, addr[1], reason, self.period)

    def flush(self) -> None:
        """Report the counts whose period is over (cheap when none is)."""
        now = self.clock()
        if now >= self._due:
            self._roll(now)

    def close(self) -> None:
        """Report every count still held."""
        self._roll(math.inf)

    def _roll(self, now: float) -> None:
        for key in [k for k, (until, _) in self._kinds.items() if now >= until]:
            more = self._kinds.pop(key)[1]
            if more:
                self.log.warning("refused %d more datagram(s) from %s: %s (within %g s of the first)",
                                 more, key[1], key[0], self.period)
        if now >= self._window_end:
            if self._unlogged:
                self.log.warning("refused %d more datagram(s) of other kinds or sources in the last %g s "
                                 "(more than %d refusal lines)", self._unlogged, self.period, self.lines)
            self._unlogged = self._written = 0
            self._window_end = now + self.period
        self._due = min((until for until, _ in self._kinds.values()), default=math.inf)
        if self._unlogged:
            self._due = min(self._due, self._window_end)
