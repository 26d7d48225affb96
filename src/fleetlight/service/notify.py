"""systemd's notify protocol (``sd_notify(3)``), spoken by hand: one datagram per message.

With ``Type=notify`` systemd waits for ``READY=1`` before it counts the service as
started, and with ``WatchdogSec=`` it kills and restarts a service that has not sent
``WATCHDOG=1`` within that time. The service loop sends ``WATCHDOG=1`` after its updates
(at half the watchdog interval), so the watchdog is tied to the loop: a loop stuck in an
update is restarted, a loop waiting for a broker is not.

The protocol (``sd_notify(3)``, "Notes"): ``NOTIFY_SOCKET`` names an ``AF_UNIX``
datagram socket, a path, or an abstract name when it starts with ``@``; each message is
newline-separated ``KEY=VALUE`` assignments. ``WATCHDOG_USEC`` (and ``WATCHDOG_PID``,
when set, naming this process) give the interval. Nothing happens when ``NOTIFY_SOCKET``
is not set.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Mapping

__all__ = ["SystemdNotifier"]

log = logging.getLogger("fleetlight.service")


class SystemdNotifier:
    """Sends notify messages to ``address`` (as in ``NOTIFY_SOCKET``) without ever
    blocking; errors (a full queue, a missing socket) are logged once and otherwise
    ignored: a supervisor's socket must not take the service down."""

    def __init__(self, address: str, *, watchdog_interval: float | None = None) -> None:
        self.address = "\0" + address[1:] if address.startswith("@") else address
        self.watchdog_interval = watchdog_interval
        """Seconds between the ``WATCHDOG=1`` the loop must send (half of
        ``WATCHDOG_USEC``), or None when systemd watches no deadline."""
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        # never block the loop: a supervisor that does not read its socket (its queue
        # full) loses messages instead of stopping the fleet's traffic lights
        self._sock.setblocking(False)
        self._failed = False

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None) -> SystemdNotifier | None:
        """A notifier when ``NOTIFY_SOCKET`` is set, else None."""
        env = os.environ if env is None else env
        address = env.get("NOTIFY_SOCKET")
        if not address:
            return None
        interval = None
        usec, pid = env.get("WATCHDOG_USEC"), env.get("WATCHDOG_PID")
        if usec and (not pid or pid == str(os.getpid())):
            try:
                interval = int(usec) / 2e6
            except ValueError:
                log.warning("ignored WATCHDOG_USEC=%r: not an integer", usec)
        return cls(address, watchdog_interval=interval)

    def notify(self, **fields: str) -> None:
        """Send ``KEY=VALUE`` lines, e.g. ``notify(READY="1", STATUS="serving")``."""
        message = "\n".join(f"{k}={v}" for k, v in fields.items()).encode()
        try:
            self._sock.sendto(message, self.address)
        except OSError as e:
            if not self._failed:
                self._failed = True
                log.warning("systemd notify socket %s: %s", self.address.lstrip("\0"), e)

    def ready(self, status: str) -> None:
        self.notify(READY="1", STATUS=status)

    def watchdog(self) -> None:
        self.notify(WATCHDOG="1")

    def status(self, status: str) -> None:
        self.notify(STATUS=status)

    def stopping(self) -> None:
        self.notify(STOPPING="1", STATUS="stopping")

    def close(self) -> None:
        self._sock.close()
