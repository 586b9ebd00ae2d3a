"""Signals while the servos may move: SIGINT, SIGTERM and SIGHUP all end the stream like Ctrl-C.

By default SIGTERM and SIGHUP end a process at once, skipping the player's ``on_stop`` and
leaving its log unflushed. While :func:`~fps_qp.rig.player.play` talks to the servos,
:class:`StopSignals` turns each of the three into an exception raised in the main thread
(:class:`KeyboardInterrupt` for SIGINT, :class:`SignalInterrupt` for the others), which
stops the stream through the same path as any fault. Two refinements:

* :meth:`StopSignals.critical` defers a signal to the end of a short block (a goal sent
  and its bookkeeping), so the log holds exactly the goals that went out;
* after :meth:`StopSignals.stop` (the stop sequence has begun: torque off, the log closed)
  a signal is only recorded, so a second Ctrl-C cannot cut the stop short.

Handlers are installed only in the main thread, and only over a signal's default
disposition: a signal that the application handles or ignores (``nohup`` ignores SIGHUP)
is left as it is.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

__all__ = ["SignalInterrupt", "StopSignals", "interruption_text"]

_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class SignalInterrupt(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived while playing; handled wherever Ctrl-C is.

    Attributes:
        signum: The signal number.
        name: Its name (``SIGTERM``).
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.name = signal.Signals(signum).name
        super().__init__(self.name)


def interruption_text(err: KeyboardInterrupt) -> str:
    """``interrupted (Ctrl-C)``, or ``interrupted (SIGTERM)`` for a :class:`SignalInterrupt`."""
    return f"interrupted ({err.name})" if isinstance(err, SignalInterrupt) else "interrupted (Ctrl-C)"


def _interrupt(signum: int) -> KeyboardInterrupt:
    return KeyboardInterrupt() if signum == signal.SIGINT else SignalInterrupt(signum)


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP as exceptions, for the ``with`` block (module docstring).

    Attributes:
        pending: A signal that arrived while deferred or after the stop, not yet raised.
    """

    def __init__(self) -> None:
        self._previous: dict[int, Any] = {}
        self._deferring = False
        self._stopped = False
        self.pending: int | None = None

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in _SIGNALS:
                if signal.getsignal(signum) in (signal.SIG_DFL, signal.default_int_handler):
                    self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self._stopped or self._deferring:
            if self.pending is None:
                self.pending = signum
            return
        raise _interrupt(signum)

    @contextmanager
    def critical(self) -> Iterator[None]:
        """Defer a signal to the end of the block; raise it there unless the block raised."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False
        if self.pending is not None and not self._stopped:
            signum, self.pending = self.pending, None
            raise _interrupt(signum)

    def stop(self) -> None:
        """The stop sequence begins: from now on a signal is recorded, never raised."""
        self._stopped = True
