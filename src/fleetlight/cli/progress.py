"""Progress of long work on stderr: a rich bar on a terminal, plain lines in a log.

On a terminal, :func:`progress` shows a transient rich bar with the time left. When stderr is
a file or a pipe (a CI log, ``2> run.log``), a bar would be written once, at the end; there it
writes a plain line instead (``simulated 40 / 600 s (7%), 1m02s elapsed, about 13m left``)
at least every :data:`PLAIN_EVERY` seconds, from a ticker thread, so that a step that takes
longer than that still gets its line, and one line at the end.

>>> clock = iter([0.0, 30.0]).__next__
>>> line = PlainLine("simulated", total=600.0, unit=" s", clock=clock)
>>> line.update(60.0)
>>> line.text()
'simulated 60 / 600 s (10%), 30s elapsed, about 4m30s left'
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Protocol

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["PLAIN_EVERY", "PlainLine", "Ticker", "duration_text", "progress"]

PLAIN_EVERY = 10.0
"""Seconds between two plain progress lines when stderr is not a terminal (at most)."""


def duration_text(seconds: float) -> str:
    """A duration as a person reads it.

    >>> duration_text(4.2), duration_text(62), duration_text(3725)
    ('4s', '1m02s', '1h02m')
    """
    s = max(0, round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


class PlainLine:
    """The state of one piece of work and its one-line description (thread-safe enough:
    one writer, readers see a float)."""

    def __init__(
        self,
        label: str,
        *,
        total: float | None,
        unit: str = "",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.done = 0.0
        self._clock = clock
        self._start = clock()

    def update(self, done: float) -> None:
        self.done = done

    def text(self) -> str:
        elapsed = self._clock() - self._start
        ago = f"{duration_text(elapsed)} elapsed"
        if self.total is None:
            return (
                f"{self.label} {self.done:,.0f}{self.unit}, {ago}"
                if self.done
                else f"{self.label}: {ago}"
            )
        frac = self.done / self.total if self.total > 0 else 1.0
        head = (
            f"{self.label} {self.done:,.0f} / {self.total:,.0f}{self.unit}"
            f" ({math.floor(100 * min(frac, 1.0)):.0f}%), {ago}"
        )
        if 0 < frac < 1:
            return f"{head}, about {duration_text(elapsed * (1 - frac) / frac)} left"
        return head


class _Waiter(Protocol):
    def wait(self, timeout: float | None = None) -> bool: ...


class Ticker:
    """Calls ``emit(line.text())`` every ``every`` seconds until stopped (in its own
    thread when started with :meth:`start`; :meth:`run` is the loop, for tests)."""

    def __init__(
        self,
        line: PlainLine,
        emit: Callable[[str], None],
        *,
        every: float = PLAIN_EVERY,
        stopped: _Waiter | None = None,
    ) -> None:
        self.line = line
        self.emit = emit
        self.every = every
        self._stopped: _Waiter = stopped if stopped is not None else threading.Event()
        self._thread: threading.Thread | None = None
        self.emitted = 0

    def run(self) -> None:
        while not self._stopped.wait(self.every):
            self.emit(self.line.text())
            self.emitted += 1

    def start(self) -> None:
        self._thread = threading.Thread(target=self.run, name="progress", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        stopped = self._stopped
        if isinstance(stopped, threading.Event):
            stopped.set()
        if self._thread is not None:
            self._thread.join()
        if self.emitted:  # work that took longer than a line's interval: how it ended
            self.emit(self.line.text())


@contextlib.contextmanager
def progress(
    console: Console,
    label: str,
    *,
    total: float | None,
    unit: str = "",
    count: bool = False,
    every: float = PLAIN_EVERY,
) -> Iterator[Callable[[float], None]]:
    """Yields ``update(done)``; shows the work's progress on ``console`` (stderr) while the
    block runs: a rich bar on a terminal, else a plain line at least every ``every`` s (and
    a last one if it wrote any: work shorter than that writes nothing). ``total`` None:
    work of unknown length (elapsed time only). ``count``: the work is a count of items
    (``12/50``), not a quantity of ``unit``."""
    if console.is_terminal:
        columns: list[ProgressColumn] = [TextColumn(f"[bold]{label}"), BarColumn()]
        if total is not None:
            columns.append(
                MofNCompleteColumn()
                if count
                else TextColumn("{task.completed:,.0f} / {task.total:,.0f}" + unit)
            )
        columns += [TextColumn("elapsed"), TimeElapsedColumn()]
        if total is not None:
            columns += [TextColumn("eta"), TimeRemainingColumn()]
        with Progress(*columns, console=console, transient=True) as bar:
            task = bar.add_task(label, total=total)
            yield lambda done: bar.update(task, completed=done)
        return
    line = PlainLine(label, total=total, unit="" if count else unit)
    ticker = Ticker(
        line, lambda text: console.print(text, soft_wrap=True, markup=False), every=every
    )
    ticker.start()
    try:
        yield line.update
    finally:
        ticker.stop()
