"""Progress of the long evaluation stages (Figure 6, Table I) on stderr, instead of minutes of silence.

Lines look like ``fig6: PU 3/9 episodes, 41 s`` (stage, what, done/total unit, seconds since the stage began). On a
terminal the in-between heartbeats (``table1: HDU+BVU 800/2001 steps, episode 1/3, 30 s``) rewrite one line in
place; anywhere else (a log file, a pipe, CI) every line is a plain line with no cursor escapes, and heartbeats come
at most every ``interval`` seconds.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

_CLEAR = "\r\x1b[K"  # carriage return + erase to end of line (terminals only)


class Progress:
    """Progress reports of one evaluation stage.

    stage: the prefix ("fig6"); enabled: False prints nothing; stream: where to write (default: ``sys.stderr``
    at the time of each write); interval: seconds between heartbeats when the stream is not a terminal;
    clock: seconds, monotonic (``time.monotonic``; a test may pass its own).
    """

    def __init__(self, stage: str, enabled: bool = True, stream: TextIO | None = None, interval: float = 30.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not isinstance(enabled, bool):
            raise ValueError(f"progress={enabled!r}: must be true or false")
        self.stage, self.enabled, self.interval, self.clock = stage, enabled, float(interval), clock
        self._stream = stream
        self.start = self._last = clock()
        self._pending = False  # a heartbeat written in place on a terminal, without its newline yet

    @property
    def stream(self) -> TextIO:
        return sys.stderr if self._stream is None else self._stream

    def _tty(self) -> bool:
        try:
            return bool(self.stream.isatty())
        except (AttributeError, ValueError):  # no isatty, or a closed stream
            return False

    def elapsed(self) -> float:
        """Seconds since the stage began."""
        return self.clock() - self.start

    def _line(self, text: str) -> str:
        return f"{self.stage}: {text}, {self.elapsed():.0f} s"

    def _write(self, line: str, in_place: bool = False) -> None:
        tty = self._tty()
        prefix = _CLEAR if tty and self._pending else ""
        if in_place and tty:
            self.stream.write(f"{prefix or chr(13)}{line}")
            self._pending = True
        else:
            self.stream.write(f"{prefix}{line}\n")
            self._pending = False
        self.stream.flush()
        self._last = self.clock()

    def report(self, what: str, done: int, total: int | None, unit: str, detail: str = "") -> None:
        """One line for a finished unit: ``<stage>: <what> <done>/<total> <unit>[, <detail>], <s> s``."""
        if self.enabled:
            count = f"{done}/{total}" if total is not None else f"{done}"
            self._write(self._line(f"{what} {count} {unit}" + (f", {detail}" if detail else "")))

    def heartbeat(self, what: str, done: int, total: int | None, unit: str, detail: str = "") -> None:
        """Progress inside a unit (e.g. the steps of an episode): in place on a terminal (at most once a second),
        else a plain line at most every ``interval`` s."""
        if not self.enabled:
            return
        wait = 1.0 if self._tty() else self.interval
        if self.clock() - self._last < wait:
            return
        count = f"{done}/{total}" if total is not None else f"{done}"
        self._write(self._line(f"{what} {count} {unit}" + (f", {detail}" if detail else "")), in_place=True)

    def note(self, text: str) -> None:
        """A one-off line: ``<stage>: <text>, <s> s``."""
        if self.enabled:
            self._write(self._line(text))

    def done(self, text: str = "done") -> None:
        """The closing line of the stage."""
        self.note(text)
