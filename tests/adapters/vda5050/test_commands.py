"""The pause command state machine: change only, fresh ids, confirmation, re-send, no
stopPause to a robot that is not paused, and refused STOPs."""

from __future__ import annotations

import itertools

import pytest

from fleetlight.adapters.vda5050.commands import Fault, PauseState, carried, observe, plan
from fleetlight.adapters.vda5050.messages import AgvError


def ids() -> itertools.count[int]:
    return itertools.count(1)


def planner():  # type: ignore[no-untyped-def]
    counter = ids()
    return lambda: f"id{next(counter)}"


def test_first_signal_always_goes_out() -> None:
    s, cmd = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=planner())
    assert cmd is not None
    assert cmd.pause
    assert cmd.action_id == "id1"
    assert not cmd.resend
    assert s.attempts == 1


def test_same_signal_again_sends_nothing() -> None:
    new = planner()
    s, _ = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=True, action_states={})
    s, cmd = plan(s, pause=True, now=5.0, resend_after=1.0, new_id=new)
    assert cmd is None


def test_change_sends_a_new_command_with_a_fresh_id() -> None:
    new = planner()
    s, a = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=True, action_states={})
    s, b = plan(s, pause=False, now=0.1, resend_after=1.0, new_id=new)
    assert a is not None
    assert b is not None
    assert not b.pause
    assert b.action_id != a.action_id


def test_unconfirmed_command_is_resent_after_the_timeout_with_the_same_id() -> None:
    new = planner()
    s, a = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s, none = plan(s, pause=True, now=0.9, resend_after=1.0, new_id=new)
    assert none is None
    s, again = plan(s, pause=True, now=1.0, resend_after=1.0, new_id=new)
    assert a is not None
    assert again is not None
    assert again.resend
    assert again.action_id == a.action_id
    assert s.attempts == 2


def test_confirmation_by_state_paused_stops_resends() -> None:
    new = planner()
    s, _ = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=True, action_states={})
    s, go = plan(s, pause=False, now=1.0, resend_after=1.0, new_id=new)
    assert go is not None
    s = observe(s, paused=False, action_states={})
    assert s.confirmed
    _, cmd = plan(s, pause=False, now=10.0, resend_after=1.0, new_id=new)
    assert cmd is None


@pytest.mark.parametrize("paused", [False, None])
def test_no_stop_pause_to_a_robot_that_was_never_paused(paused: bool | None) -> None:
    s = observe(PauseState(), paused=paused, action_states={})
    s, cmd = plan(s, pause=False, now=0.0, resend_after=1.0, new_id=planner())
    assert cmd is None
    assert s.sent is None


def test_go_after_a_pause_that_never_took_sends_nothing_until_the_robot_pauses() -> None:
    new = planner()
    s, _ = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=False, action_states={})  # the startPause is still on its way
    s, cmd = plan(s, pause=False, now=0.1, resend_after=1.0, new_id=new)
    assert cmd is None
    s = observe(s, paused=True, action_states={})  # ... and then it landed
    _, cmd = plan(s, pause=False, now=0.2, resend_after=1.0, new_id=new)
    assert cmd is not None
    assert not cmd.pause


def test_no_start_pause_to_a_robot_that_is_paused_already() -> None:
    s = observe(PauseState(), paused=True, action_states={})
    _, cmd = plan(s, pause=True, now=0.0, resend_after=1.0, new_id=planner())
    assert cmd is None


def _error(**refs: str) -> AgvError:
    return AgvError(
        error_type="instantActionError",
        level="WARNING",
        description="instant action is not executable",
        references=tuple(refs.items()),
    )


def test_an_error_naming_the_start_pause_is_a_refused_stop() -> None:
    new = planner()
    s, a = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    assert a is not None
    s = observe(
        s,
        paused=False,
        action_states={},
        errors=[_error(topic="instantActions", actionId=a.action_id)],
    )
    assert s.refused is not None
    assert s.refused.fault is Fault.ERROR
    assert "not executable" in s.refused.detail


def test_an_error_naming_the_message_that_carried_it_is_a_refused_stop() -> None:
    # e.g. vda-5050-lib refusing a whole message: "Invalid VDA 5050 Version"
    new = planner()
    s, _ = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s = carried(s, 4)
    other = observe(
        s, paused=False, action_states={}, errors=[_error(topic="instantActions", headerId="3")]
    )
    assert not other.stop_refused
    s = observe(
        s, paused=False, action_states={}, errors=[_error(topic="instantActions", headerId="4")]
    )
    assert s.stop_refused


def test_failed_start_pause_of_a_robot_not_paused_is_a_refused_stop() -> None:
    new = planner()
    s, a = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    assert a is not None
    paused = observe(s, paused=True, action_states={a.action_id: "FAILED"})  # "already paused"
    assert not paused.stop_refused
    s = observe(s, paused=False, action_states={a.action_id: "FAILED"})
    assert s.refused is not None
    assert s.refused.fault is Fault.FAILED


def test_unconfirmed_stop_is_refused_after_confirm_within_and_resent_meanwhile() -> None:
    new = planner()
    kw = {"resend_after": 1.0, "confirm_within": 3.0, "new_id": new}
    s, _ = plan(PauseState(), pause=True, now=0.0, **kw)  # type: ignore[arg-type]
    s, _ = plan(s, pause=True, now=2.5, **kw)  # type: ignore[arg-type]
    assert not s.stop_refused
    s, _ = plan(s, pause=True, now=3.0, **kw)  # type: ignore[arg-type]
    assert s.refused is not None
    assert s.refused.fault is Fault.UNCONFIRMED
    s, cmd = plan(s, pause=True, now=3.5, **kw)  # type: ignore[arg-type]
    assert cmd is not None
    assert cmd.resend
    assert s.stop_refused


def test_refused_stop_clears_when_seen_paused_or_released() -> None:
    new = planner()
    s, _ = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, confirm_within=1.0, new_id=new)
    s, _ = plan(s, pause=True, now=1.0, resend_after=1.0, confirm_within=1.0, new_id=new)
    assert s.stop_refused
    assert not observe(s, paused=True, action_states={}).stop_refused
    s = observe(s, paused=False, action_states={})
    assert s.stop_refused
    released, cmd = plan(s, pause=False, now=1.1, resend_after=1.0, new_id=new)
    assert not released.stop_refused
    assert cmd is None  # it never paused: no stopPause either


def test_confirmation_by_action_state_finished() -> None:
    new = planner()
    s, a = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    assert a is not None
    s = observe(s, paused=None, action_states={a.action_id: "FINISHED"})
    assert s.confirmed


def test_failed_action_is_not_a_confirmation() -> None:
    new = planner()
    s, a = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    assert a is not None
    s = observe(s, paused=False, action_states={a.action_id: "FAILED"})
    assert not s.confirmed
    _, again = plan(s, pause=True, now=1.5, resend_after=1.0, new_id=new)
    assert again is not None
    assert again.resend


def test_stale_state_of_the_old_pause_is_not_a_confirmation() -> None:
    new = planner()
    s, _ = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=True, action_states={})
    s, _ = plan(s, pause=False, now=1.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=True, action_states={})  # sent before our stopPause arrived
    assert not s.confirmed


def test_robot_that_lost_its_pause_is_told_again() -> None:
    # e.g. the AGV paused itself on a lost link, or was resumed by hand
    new = planner()
    s, _ = plan(PauseState(), pause=False, now=0.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=False, action_states={})
    s = observe(s, paused=True, action_states={})
    s, cmd = plan(s, pause=False, now=0.2, resend_after=1.0, new_id=new)
    assert cmd is not None
    assert not cmd.pause
    assert not cmd.resend


def test_no_resend_while_the_robot_is_offline() -> None:
    new = planner()
    s, _ = plan(PauseState(), pause=True, now=0.0, resend_after=1.0, new_id=new)
    s, cmd = plan(s, pause=True, now=5.0, resend_after=1.0, online=False, new_id=new)
    assert cmd is None
    _, cmd = plan(s, pause=True, now=5.1, resend_after=1.0, online=True, new_id=new)
    assert cmd is not None
    assert cmd.resend
