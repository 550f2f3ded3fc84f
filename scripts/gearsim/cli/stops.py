"""Ctrl-C and SIGTERM as one clean stop (:func:`stop_signals`), for the command
(:func:`gearsim.cli.main`) and for the ``gear`` program from its first line
(:func:`gearsim.cli.console`, before it imports the rest of the harness: this module imports
only the standard library's lightest parts)."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from typing import Iterator

__all__ = ["Stopped", "STOP_GRACE_S", "stop_signals"]


class Stopped:
    """What stopped the run: ``reason`` (None until a signal came) and the exit ``status``."""

    def __init__(self) -> None:
        self.reason: str | None = None
        self.status = 130


#: Seconds a stopped run may take to wind down before the process leaves regardless.
STOP_GRACE_S = 30.0


def _leave(stopped: Stopped) -> None:
    """The last resort after a signal: remove the extracted FMUs and exit at once."""
    from ..fmu import remove_extracted

    remove_extracted()
    print(f"gear: {stopped.reason} (did not wind down within {STOP_GRACE_S:g} s)",
          file=sys.stderr, flush=True)
    os._exit(stopped.status)


@contextlib.contextmanager
def stop_signals() -> Iterator[Stopped]:
    """SIGTERM behaves as Ctrl-C: both raise ``KeyboardInterrupt`` in the main thread once
    (later ones are ignored while the run winds down), so that every ``finally`` and ``atexit``
    cleanup runs (finished blocks kept, extracted FMUs removed)."""
    stopped = Stopped()

    def handler(signum, _frame):
        if stopped.reason is not None:
            return  # once: the first signal is being handled
        name = signal.Signals(signum).name
        stopped.reason = f"stopped by {name}"
        stopped.status = 128 + signum
        # Should the winding down hang (a cluster that does not close), leave anyway.
        watchdog = threading.Timer(STOP_GRACE_S, _leave, (stopped,))
        watchdog.daemon = True
        watchdog.start()
        raise KeyboardInterrupt(name)

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, handler)
        except (ValueError, OSError):  # not the main thread: leave the signals alone
            pass
    try:
        yield stopped
    finally:
        for sig, old in previous.items():
            # After a signal the process is on its way out: later signals stay ignored.
            signal.signal(sig, signal.SIG_IGN if stopped.reason is not None else old)
