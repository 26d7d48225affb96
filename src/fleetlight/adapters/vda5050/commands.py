"""STOP / GO as VDA 5050 pause commands: a small pure state machine per robot.

STOP is ``startPause``, GO is ``stopPause`` (every robot must support both). Per robot:

- **send on change only**: a command goes out when the wanted pause state differs from the
  last command sent, or, with nothing pending, from what the robot reports in
  ``state.paused`` (it was resumed by hand, or rebooted); the first signal of a robot
  always goes out (fleet control announces itself, and a robot that was paused by an
  earlier coordinator learns the current answer);
- every new command gets a **fresh actionId**;
- **confirmation**: the robot's ``state.paused`` equals the command, or its
  ``instantActionStates`` reports the actionId FINISHED;
- **re-send**: a command not confirmed ``resend_after`` seconds after it went out is sent
  again with the **same actionId**, so that a robot which did receive the first copy
  can recognise the repeat (pausing is idempotent either way); nothing is lost and
  nothing runs twice. A FAILED action state is not a confirmation: it is re-sent too.
  While the robot's link is down nothing is re-sent; when it is back, at once.

Replan requests of the ``precedence`` policy (``SignalMap.replans``) are passed on as
fleetlight's own instant action ``fleetlight.replan`` (see
:func:`~fleetlight.adapters.vda5050.messages.replan_action`): once per request (the
coordinator repeats a request that is still needed after ``replan_retry`` seconds), never
re-sent by this machine, and never confirmed: they change no signal.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

__all__ = ["Command", "PauseState", "observe", "plan"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Command:
    """A pause command to publish: ``pause`` True is startPause, False stopPause."""

    pause: bool
    action_id: str
    resend: bool = False
    """A repeat of an unconfirmed command (same actionId)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PauseState:
    """What fleet control knows of one robot's pause state."""

    reported: bool | None = None
    """The robot's last ``state.paused`` (None: not reported yet)."""
    sent: Command | None = None
    """The last command sent."""
    sent_at: float = 0.0
    confirmed: bool = False
    """``sent`` is confirmed by the robot."""
    attempts: int = 0
    """How often ``sent`` went out (1 + re-sends)."""


def observe(
    state: PauseState, *, paused: bool | None, action_states: Mapping[str, str]
) -> PauseState:
    """Take a robot's ``state.paused`` and action states (actionId -> actionStatus)."""
    confirmed = state.confirmed
    sent = state.sent
    if sent is not None and not confirmed:
        status = action_states.get(sent.action_id)
        confirmed = (paused is not None and paused == sent.pause) or status == "FINISHED"
    return replace(
        state, reported=paused if paused is not None else state.reported, confirmed=confirmed
    )


def plan(
    state: PauseState,
    *,
    pause: bool,
    now: float,
    resend_after: float,
    online: bool = True,
    new_id: Callable[[], str],
) -> tuple[PauseState, Command | None]:
    """The command to send now for a robot that should be paused (``pause``), if any.

    ``now``: any monotonic clock (s). ``online``: the robot's link is up (no re-sends
    while it is down).
    """
    sent = state.sent
    changed = (
        sent is None
        or sent.pause != pause
        or (state.confirmed and state.reported is not None and state.reported != pause)
    )
    if changed:
        cmd = Command(pause=pause, action_id=new_id())
        return PauseState(reported=state.reported, sent=cmd, sent_at=now, attempts=1), cmd
    assert sent is not None
    if not state.confirmed and online and now - state.sent_at >= resend_after:
        cmd = Command(pause=pause, action_id=sent.action_id, resend=True)
        return replace(state, sent_at=now, attempts=state.attempts + 1), cmd
    return state, None
