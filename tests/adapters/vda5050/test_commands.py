"""The pause command state machine: change only, fresh ids, confirmation, re-send."""

from __future__ import annotations

import itertools

from fleetlight.adapters.vda5050.commands import PauseState, observe, plan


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
    s, _ = plan(PauseState(), pause=False, now=0.0, resend_after=1.0, new_id=new)
    s = observe(s, paused=False, action_states={})
    assert s.confirmed
    _, cmd = plan(s, pause=False, now=10.0, resend_after=1.0, new_id=new)
    assert cmd is None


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
