"""A Zenoh router in one process, for machines without ``rmw_zenohd`` (tests, demos).

    python -m fleetlight.adapters.ros2.router --listen tcp/127.0.0.1:7447

It prints ``ready <endpoint>`` on stdout once it listens and runs until SIGINT or
SIGTERM. A ROS 2 installation has its own: ``ros2 run rmw_zenoh_cpp rmw_zenohd``.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator

import zenoh

from fleetlight.adapters.ros2.session import router_config

__all__ = ["main", "open_router", "spawn_router"]


def open_router(listen: str) -> zenoh.Session:
    """A Zenoh session in router mode listening on ``listen`` (multicast scouting off)."""
    return zenoh.open(router_config(listen))


@contextlib.contextmanager
def spawn_router(listen: str | None = None) -> Iterator[str]:
    """A router in a child process for the ``with`` block; yields its endpoint once it
    listens (``listen`` defaults to a free port on 127.0.0.1), stops it on exit."""
    if listen is None:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            listen = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fleetlight.adapters.ros2.router", "--listen", listen],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        if not proc.stdout.readline().startswith("ready"):
            raise RuntimeError(f"the Zenoh router did not start on {listen}")
        yield listen
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--listen", default="tcp/127.0.0.1:7447", help="endpoint to listen on")
    args = parser.parse_args(argv)
    try:
        session = open_router(args.listen)
    except zenoh.ZError as e:
        sys.stderr.write(f"router: error: cannot listen on {args.listen}: {e}\n")
        return 1
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    sys.stdout.write(f"ready {args.listen}\n")
    sys.stdout.flush()
    done.wait()
    session.close()  # type: ignore[no-untyped-call]  # zenoh's stub lacks it
    return 0


if __name__ == "__main__":
    sys.exit(main())
