"""Progress of long work: a bar on a terminal, plain lines in a log (issue 21)."""

from __future__ import annotations

import io

from rich.console import Console

from fleetlight.cli.progress import PlainLine, Ticker, duration_text, progress


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class _Stopped:
    """Stands for the ticker's stop event: ``wait`` says "not stopped" ``n`` times."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.waits: list[float | None] = []

    def wait(self, timeout: float | None = None) -> bool:
        self.waits.append(timeout)
        self.n -= 1
        return self.n < 0


def test_a_plain_line_says_how_far_how_long_and_how_long_left() -> None:
    clock = _Clock()
    line = PlainLine("trials", total=1500, clock=clock)
    clock.now = 120.0
    line.update(300)
    assert line.text() == "trials 300 / 1,500 (20%), 2m00s elapsed, about 8m00s left"
    line.update(1500)
    assert line.text() == "trials 1,500 / 1,500 (100%), 2m00s elapsed"


def test_work_of_unknown_length_says_how_long_it_has_taken() -> None:
    clock = _Clock()
    line = PlainLine("preparing", total=None, clock=clock)
    clock.now = 3725.0
    assert line.text() == "preparing: 1h02m elapsed"
    line.update(12)
    assert line.text() == "preparing 12, 1h02m elapsed"


def test_the_ticker_writes_a_line_every_interval_and_one_at_the_end() -> None:
    lines: list[str] = []
    stopped = _Stopped(3)
    line = PlainLine("simulated", total=600.0, unit=" s", clock=_Clock())
    ticker = Ticker(line, lines.append, every=10.0, stopped=stopped)
    ticker.run()
    assert stopped.waits == [10.0] * 4
    assert len(lines) == 3
    line.update(600.0)
    ticker.stop()
    assert lines[-1].startswith("simulated 600 / 600 s (100%)")


def test_work_shorter_than_an_interval_writes_nothing_to_a_log() -> None:
    lines: list[str] = []
    ticker = Ticker(PlainLine("x", total=1.0), lines.append, stopped=_Stopped(0))
    ticker.run()
    ticker.stop()
    assert lines == []


def test_progress_in_a_log_is_plain_text_without_a_bar() -> None:
    buffer = io.StringIO()
    console = Console(file=buffer, width=40)
    assert not console.is_terminal
    with progress(console, "simulated", total=10.0, unit=" s", every=3600.0) as update:
        update(5.0)
    assert buffer.getvalue() == ""  # shorter than an interval


def test_progress_on_a_terminal_is_a_bar() -> None:
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=True, width=80)
    with progress(console, "trials", total=4, count=True) as update:
        update(4)
    assert "trials" in buffer.getvalue()


def test_durations_read_as_a_person_reads_them() -> None:
    assert [duration_text(s) for s in (0, 59.4, 60, 3599, 3600)] == [
        "0s",
        "59s",
        "1m00s",
        "59m59s",
        "1h00m",
    ]
