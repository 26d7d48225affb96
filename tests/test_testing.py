"""The shipped policy conformance check passes both policies and catches bad ones."""

from __future__ import annotations

from collections.abc import Mapping

import pytest

import fleetlight as fl
from fleetlight.testing import PolicyViolation, check_policy


class AllGo:
    name = "all-go"

    def resolve(self, zone: fl.Zone, queue: fl.ZoneQueue) -> Mapping[str, fl.Signal]:
        return {c.robot_id: fl.Signal.GO for c in queue.candidates}


class AllStop:
    name = "all-stop"

    def resolve(self, zone: fl.Zone, queue: fl.ZoneQueue) -> Mapping[str, fl.Signal]:
        return {c.robot_id: fl.Signal.STOP for c in queue.candidates}


@pytest.mark.slow
def test_paper_policy_conforms() -> None:
    check_policy(fl.PaperPolicy(), cases=30)


@pytest.mark.slow
def test_precedence_policy_conforms_and_its_followers_never_touch() -> None:
    check_policy("precedence", cases=30, contacts=True)


def test_letting_everybody_go_is_caught() -> None:
    with pytest.raises(PolicyViolation, match="both told GO into one conflict"):
        check_policy(AllGo(), cases=30)


def test_stopping_everybody_is_caught() -> None:
    with pytest.raises(PolicyViolation, match="lets nobody go"):
        check_policy(AllStop(), cases=30)
