"""A Zenoh router in one process, for machines without ``rmw_zenohd`` (tests, demos).

    python -m fleetlight.adapters.ros2.router --listen tcp/127.0.0.1:7447

It prints ``ready <endpoint>`` on stdout once it listens and runs until SIGINT or
SIGTERM. A ROS 2 installation has its own: ``ros2 run rmw_zenoh_cpp rmw_zenohd``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

import zenoh

from fleetlight.adapters.ros2.session import router_config

__all__ = ["main", "open_router"]


def open_router(listen: str) -> zenoh.Session:
    """A Zenoh session in router mode listening on ``listen`` (multicast scouting off)."""
    return zenoh.open(router_config(listen))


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
