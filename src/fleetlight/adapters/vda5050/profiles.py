"""How one fleet speaks VDA 5050: its release, the exact header ``version`` it expects,
and the known deviations of the stack it runs (a compatibility setting). Pure values.

Releases differ in what fleetlight reads and writes (VDA 5050 2.0.0, 2.1.0 and 3.0.0, and
their JSON schemas, shipped in ``schemas/``):

============================  ==================  ==================  ===================
                              2.0.0               2.1.0               3.0.0
============================  ==================  ==================  ===================
topics                        ``uagv/v2/...``     ``uagv/v2/...``     ``vda5050/v3/...``
position (state, vis.)        ``agvPosition``     ``agvPosition``     ``mobileRobotPosition``
instant action                ``actionType`` and  ``actionType``      ``actionType``
                              ``actionName`` [1]
last will                     ``CONNECTIONBROKEN`` ``CONNECTIONBROKEN`` ``CONNECTION_BROKEN``
zones (``responses``)         no                  no                  yes
============================  ==================  ==================  ===================

[1] 2.0.0's schema requires ``actionName`` (an erratum, fixed in 2.1.0); both are written.

A **compatibility setting** names a stack that deviates from its release, and what changes:

- ``vda-5050-lib`` (npm ``vda-5050-lib`` 1.x, coatyio; speaks 1.1.0 and 2.0.0): the list
  of an ``instantActions`` message is called ``instantActions`` (the 1.1 name) instead of
  ``actions``; the library also puts any instant action it does not know into the AGV's
  ``errors``, so fleetlight's own ``fleetlight.replan`` is not sent. Messages are built
  and validated as the release says, then renamed (:func:`~.messages.apply_compat`).

>>> p = Profile(release=Release.V2_0, compat=Compat.VDA_5050_LIB)
>>> p.header_version, p.major, p.actions_key, p.replan_actions
('2.0.0', 'v2', 'instantActions', False)
>>> Profile(release=Release.V3_0, header_version="3.0").header_version
'3.0'
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from fleetlight.adapters.vda5050.topics import Release, Version
from fleetlight.core._typing import parse_enum

__all__ = ["Compat", "Profile"]


class Compat(Enum):
    """A known stack's deviations from its release (``[vda5050] compat``)."""

    NONE = "none"
    VDA_5050_LIB = "vda-5050-lib"

    @classmethod
    def parse(cls, value: Compat | str) -> Compat:
        known = ", ".join(repr(c.value) for c in cls)
        return parse_enum(
            cls, value, error=lambda v: f"VDA 5050 compat must be one of {known}, got {v!r}"
        )


_DOWN = {
    Release.V2_0: frozenset({"CONNECTIONBROKEN", "OFFLINE"}),
    Release.V2_1: frozenset({"CONNECTIONBROKEN", "OFFLINE"}),
    Release.V3_0: frozenset({"CONNECTION_BROKEN", "OFFLINE"}),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class Profile:
    """A release as one fleet speaks it."""

    release: Release = Release.V3_0
    header_version: str = ""
    """The ``version`` written into every message (empty: the release's own, e.g.
    ``"2.0.0"``); some stacks accept only their exact string."""
    compat: Compat = Compat.NONE

    def __post_init__(self) -> None:
        object.__setattr__(self, "release", Release.parse(self.release))
        object.__setattr__(self, "compat", Compat.parse(self.compat))
        if not self.header_version:
            object.__setattr__(self, "header_version", self.release.value)

    @classmethod
    def of(cls, value: Profile | Release | Version | str) -> Profile:
        """A profile from a profile, a release or a major version (``v2`` is 2.1.0)."""
        return value if isinstance(value, Profile) else cls(release=Release.parse(value))

    @property
    def version(self) -> Version:
        """The major version (topics' second level)."""
        return self.release.major

    @property
    def major(self) -> str:
        return self.release.major.value

    @property
    def v2(self) -> bool:
        return self.release.major is Version.V2

    @property
    def zones(self) -> bool:
        """The release has RELEASE zones (``zoneSet`` in, ``responses`` out)."""
        return self.release is Release.V3_0

    @property
    def down_states(self) -> frozenset[str]:
        """``connectionState`` values that mean the robot's link is gone."""
        return _DOWN[self.release]

    @property
    def actions_key(self) -> str:
        """The name of an ``instantActions`` message's list on the wire."""
        return "instantActions" if self.compat is Compat.VDA_5050_LIB else "actions"

    @property
    def writes_action_name(self) -> bool:
        """2.0.0's schema requires ``actionName`` in each instant action (erratum)."""
        return self.release is Release.V2_0

    @property
    def replan_actions(self) -> bool:
        """fleetlight's own ``fleetlight.replan`` action may be sent (the stack does not
        report unknown actions as errors)."""
        return self.compat is not Compat.VDA_5050_LIB
