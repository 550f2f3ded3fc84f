"""The progress line of long runs (gearsim.progress): what it says, how often it redraws, and
that it writes nothing when it is off."""

from __future__ import annotations

import io

from gearsim.progress import MIN_INTERVAL_S, Progress


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _lines(text: str) -> list[str]:
    return [s.rstrip() for s in text.split("\r") if s.strip()]


def test_the_line_counts_rates_and_estimates_the_time_left():
    clock, out = _Clock(), io.StringIO()
    bar = Progress(400, desc="plane", unit="cell", file=out, clock=clock)
    clock.t += 2.0
    bar.update(100)
    line = bar.line(width=100)
    assert line.startswith("plane:  25%|")
    assert "| 100/400 cells [00:02<00:06, 50 cells/s]" in line
    assert len(line) <= 100
    clock.t += 6.0
    bar.update(300)
    assert bar.line(width=100).startswith("plane: 100%|" + "█" * 10)
    bar.close()
    assert out.getvalue().endswith("\n")
    assert "400/400 cells [00:08<00:00, 50 cells/s]" in _lines(out.getvalue())[-1]


def test_a_resumed_run_rates_only_its_own_units():
    clock = _Clock()
    bar = Progress(100, initial=60, desc="plane", unit="cell", file=io.StringIO(), clock=clock)
    assert bar.line(width=90).startswith("plane:  60%|")
    clock.t += 4.0
    bar.update(20)
    assert "80/100 cells [00:04<00:04, 5.0 cells/s]" in bar.line(width=90)


def test_redraws_are_throttled_and_the_last_is_always_drawn():
    clock, out = _Clock(), io.StringIO()
    bar = Progress(1000, desc="x", unit="cell", file=out, clock=clock)
    for _ in range(100):  # 100 updates within one interval: no redraw
        clock.t += MIN_INTERVAL_S / 200
        bar.update(1)
    assert len(_lines(out.getvalue())) == 1
    clock.t += MIN_INTERVAL_S
    bar.update(1)
    assert len(_lines(out.getvalue())) == 2
    bar.update(899)  # within the interval again
    assert len(_lines(out.getvalue())) == 2
    bar.close()
    last = _lines(out.getvalue())[-1]
    assert "1000/1000 cells" in last and " 100%|" in last
    bar.close()  # a second close writes nothing
    assert len(_lines(out.getvalue())) == 3


def test_a_shorter_line_covers_the_longer_one_before_it():
    clock, out = _Clock(), io.StringIO()
    bar = Progress(10, desc="c", unit="s", file=out, clock=clock, decimals=4)
    bar.set_note("a long note that goes away")
    clock.t += 1.0
    bar.update(1.5)
    bar.set_note("")
    clock.t += 1.0
    bar.update(1.5)
    first, second = out.getvalue().split("\r")[2:4]
    assert "1.5000/10.0000 s" in first and "a long note" in first
    assert len(second) >= len(first.rstrip())


def test_off_it_writes_nothing():
    out = io.StringIO()
    bar = Progress(10, desc="x", unit="cell", enabled=False, file=out)
    bar.update(5)
    bar.close()
    assert out.getvalue() == ""
