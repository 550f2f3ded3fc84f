"""The one-line progress display of long runs (planes, paper rows, co-simulations) on
standard error: how much of the total is done, a bar, the time spent and left, the rate, and a
note of the caller's, redrawn in place (``\\r``) at most every :data:`MIN_INTERVAL_S` seconds
and once more, complete, at the end::

    plane:  40%|████████▍            | 160/400 cells [00:01<00:01, 184 cells/s]

It is small on purpose: importing a general progress-bar package costs a plane 0.04–0.09 s
of start-up (tqdm looks its own version up among all installed distributions), more than the
2 × 1 plane's two cells take to compute.
"""

from __future__ import annotations

import shutil
import sys
import time
from typing import TextIO

__all__ = ["Progress", "MIN_INTERVAL_S"]

#: The least time between two redraws (the last one is always drawn).
MIN_INTERVAL_S = 0.1
#: The partial blocks of the bar, in eighths.
_EIGHTHS = " ▏▎▍▌▋▊▉"


def _clock(seconds: float) -> str:
    """``mm:ss``, or ``h:mm:ss`` from an hour on."""
    s = int(max(0.0, seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    """Progress of ``total`` units (``unit``, e.g. "cell") under the label ``desc``; nothing
    is written when ``enabled`` is false. ``initial``: units already done before this run
    (a resumed plane; the rate counts only this run's). ``decimals``: how the counts are
    written (0: whole numbers; a co-simulation's seconds take 4)."""

    def __init__(self, total: float, *, desc: str, unit: str, initial: float = 0,
                 enabled: bool = True, file: TextIO | None = None, decimals: int = 0,
                 clock=time.monotonic) -> None:
        self.total, self.desc, self.unit = total, desc, unit
        self.n = self.initial = initial
        self.enabled = enabled
        self.file = file
        self.decimals = decimals
        self.note = ""
        self._clock = clock
        self._start = clock()
        self._shown = -float("inf")
        self._width = 0  # of the last line drawn: a shorter one is padded over it
        self._closed = False
        if enabled:
            self._draw()

    def update(self, n: float) -> None:
        """``n`` more units done."""
        self.n += n
        if self.enabled and self._clock() - self._shown >= MIN_INTERVAL_S:
            self._draw()

    def set_note(self, text: str) -> None:
        """A note shown after the rate (shown with the next redraw)."""
        self.note = text

    def close(self) -> None:
        """The last line, drawn whatever the time since the previous one, then a newline."""
        if self._closed:
            return
        self._closed = True
        if self.enabled:
            self._draw()
            out = self.file or sys.stderr
            out.write("\n")
            out.flush()

    def line(self, width: int | None = None) -> str:
        """The text of the display (``width`` columns; default the terminal's)."""
        elapsed = self._clock() - self._start
        done = self.n - self.initial
        rate = done / elapsed if elapsed > 0 and done > 0 else None
        left = (self.total - self.n) / rate if rate else None
        frac = min(1.0, max(0.0, self.n / self.total)) if self.total > 0 else 1.0
        count = f"{self.n:.{self.decimals}f}/{self.total:.{self.decimals}f}"
        plural = self.unit if self.unit.endswith("s") else self.unit + "s"
        if rate is None:
            speed = "?"
        else:
            speed = f"{rate:.0f}" if rate >= 10 else f"{rate:.1f}" if rate >= 0.1 else f"{rate:.2g}"
        tail = (f"| {count} {plural} [{_clock(elapsed)}<"
                f"{'?' if left is None else _clock(left)}, {speed} {plural}/s"
                f"{', ' + self.note if self.note else ''}]")
        head = f"{self.desc}: {frac * 100:3.0f}%|"
        if width is None:
            width = shutil.get_terminal_size((80, 24)).columns
        cells = max(1, min(40, width - len(head) - len(tail) - 1))
        eighths = int(frac * cells * 8)
        full, part = divmod(eighths, 8)
        bar = "█" * full + (_EIGHTHS[part] if full < cells else "")
        return head + bar.ljust(cells) + tail

    def _draw(self) -> None:
        out = self.file or sys.stderr
        text = self.line()
        out.write("\r" + text.ljust(self._width))
        out.flush()
        self._width = len(text)
        self._shown = self._clock()
