"""The errors every layer may raise to its user, in a module that imports nothing, so that a
light module (an adapter's config, a parser) can raise them without loading the simulator.

>>> raise ConfigError("unknown key 'dwa.heading_wieght'")
Traceback (most recent call last):
...
fleetlight.errors.ConfigError: unknown key 'dwa.heading_wieght'
"""

from __future__ import annotations

__all__ = ["ConfigError"]


class ConfigError(ValueError):
    """A config file or mapping that cannot be used; the message names the file and key."""
