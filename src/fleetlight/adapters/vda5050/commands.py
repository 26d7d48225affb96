"""STOP / GO as VDA 5050 pause commands: a small pure state machine per robot.

STOP is ``startPause``, GO is ``stopPause`` (every robot must support both). Per robot:

- **send on change only**: a command goes out when the wanted pause state differs from the
  last command sent, or, with nothing pending, from what the robot reports in
  ``state.paused`` (it was resumed by hand, or rebooted); the first STOP of a robot
  always goes out (fleet control announces itself);
- **no stopPause to a robot that is not paused**: GO to a robot that reports
  ``paused: false`` (or never was told to pause, when it does not report ``paused``) is
  nothing to send. Robots may reject it, and some do loudly (vda-5050-lib puts a warning
  into the AGV's ``errors``); likewise no startPause to a robot that already reports
  ``paused: true`` when nothing of ours is pending;
- every new command gets a **fresh actionId**;
- **confirmation**: the robot's ``state.paused`` equals the command, or its
  ``instantActionStates`` / ``actionStates`` report the actionId FINISHED;
- **re-send**: a command not confirmed ``resend_after`` seconds after it went out is sent
  again with the **same actionId**, so that a robot which did receive the first copy
  can recognise the repeat (pausing is idempotent either way); nothing is lost and
  nothing runs twice. A FAILED action state is not a confirmation: it is re-sent too.
  While the robot's link is down nothing is re-sent; when it is back, at once.
- **a refused STOP** (:class:`StopRefusal`): a startPause the robot's own side rejects
  (an entry of its ``errors`` that references the action's id, or the ``headerId`` of an
  ``instantActions`` message that carried it; a FAILED action state while it is not
  paused) or does not confirm within ``confirm_within`` seconds of its first sending. The
  robot is then "not obeying its STOP" (``RobotReport.stop_refused``) until it is seen
  paused or it is released (GO). The command keeps being re-sent meanwhile.

Replan requests of the ``precedence`` policy (``SignalMap.replans``) are passed on as
fleetlight's own instant action ``fleetlight.replan`` (see
:func:`~fleetlight.adapters.vda5050.messages.replan_action`): once per request (the
coordinator repeats a request that is still needed after ``replan_retry`` seconds), never
re-sent by this machine, and never confirmed: they change no signal.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from enum import Enum

from fleetlight.adapters.vda5050.messages import AgvError

__all__ = ["Command", "Fault", "PauseState", "StopRefusal", "carried", "observe", "plan"]


class Fault(Enum):
    """How a robot refused a STOP."""

    ERROR = "error"
    """Its ``errors`` reference the startPause (its actionId, or its message's headerId)."""
    FAILED = "failed"
    """Its action state for the startPause is FAILED and it is not paused."""
    UNCONFIRMED = "unconfirmed"
    """Neither ``paused`` nor a FINISHED action state within ``confirm_within``."""


@dataclass(frozen=True, slots=True, kw_only=True)
class StopRefusal:
    """A STOP the robot is not obeying, and why (``detail`` quotes the robot's error)."""

    fault: Fault
    action_id: str
    detail: str

    def describe(self) -> str:
        return f"startPause {self.action_id} {self.fault.value}: {self.detail}"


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
    first_sent_at: float = 0.0
    """When ``sent`` first went out (``confirm_within`` counts from here)."""
    headers: tuple[int, ...] = ()
    """``headerId``s of the instantActions messages that carried ``sent``."""
    refused: StopRefusal | None = None
    """The robot is not obeying ``sent`` (a startPause): see :class:`StopRefusal`."""

    @property
    def stop_refused(self) -> bool:
        return self.refused is not None


def carried(state: PauseState, header_id: int) -> PauseState:
    """Note that the instantActions message ``header_id`` carried ``state.sent``."""
    return replace(state, headers=(*state.headers[-7:], int(header_id)))


def _refers(error: AgvError, sent: Command, headers: tuple[int, ...]) -> bool:
    if error.refers_to("actionId", sent.action_id):
        return True
    refs = dict(error.references)
    if refs.get("topic") != "instantActions" or "actionId" in refs:
        return False
    return any(error.refers_to("headerId", str(h)) for h in headers)


def observe(
    state: PauseState,
    *,
    paused: bool | None,
    action_states: Mapping[str, str],
    errors: Iterable[AgvError] = (),
) -> PauseState:
    """Take a robot's ``state.paused``, action states (actionId -> actionStatus) and
    ``errors``: confirmation, or a refused STOP (see the module docstring)."""
    confirmed = state.confirmed
    sent = state.sent
    refused = state.refused
    if sent is not None and not confirmed:
        status = action_states.get(sent.action_id)
        confirmed = (paused is not None and paused == sent.pause) or status == "FINISHED"
        if sent.pause and not confirmed and refused is None:
            error = next((e for e in errors if _refers(e, sent, state.headers)), None)
            if error is not None:
                refused = StopRefusal(
                    fault=Fault.ERROR,
                    action_id=sent.action_id,
                    detail=f"{error.error_type} ({error.level}): {error.description}".rstrip(),
                )
            elif status == "FAILED" and paused is not True:
                refused = StopRefusal(
                    fault=Fault.FAILED, action_id=sent.action_id, detail="action state FAILED"
                )
    if paused is True:
        refused = None  # seen paused: it obeys
    return replace(
        state,
        reported=paused if paused is not None else state.reported,
        confirmed=confirmed,
        refused=refused,
    )


def _known_paused(state: PauseState) -> bool:
    if state.reported is not None:
        return state.reported
    return state.sent is not None and state.sent.pause


def plan(
    state: PauseState,
    *,
    pause: bool,
    now: float,
    resend_after: float,
    confirm_within: float = math.inf,
    online: bool = True,
    new_id: Callable[[], str],
) -> tuple[PauseState, Command | None]:
    """The command to send now for a robot that should be paused (``pause``), if any,
    and the robot's pause state after it (a STOP unconfirmed for ``confirm_within``
    seconds becomes refused here).

    ``now``: any monotonic clock (s). ``online``: the robot's link is up (no re-sends
    while it is down, and no judgement of silence).
    """
    sent = state.sent
    if not pause and not _known_paused(state):
        # GO to a robot that is not paused: nothing to say; it is released
        if sent is None or not sent.pause:
            return state, None
        return PauseState(reported=state.reported), None  # a startPause that never took
    if pause and state.reported is True and (sent is None or (sent.pause and state.confirmed)):
        return state, None  # it stands paused already
    changed = (
        sent is None
        or sent.pause != pause
        or (state.confirmed and state.reported is not None and state.reported != pause)
    )
    if changed:
        cmd = Command(pause=pause, action_id=new_id())
        return (
            PauseState(
                reported=state.reported, sent=cmd, sent_at=now, first_sent_at=now, attempts=1
            ),
            cmd,
        )
    assert sent is not None
    if (
        pause
        and online
        and not state.confirmed
        and state.refused is None
        and now - state.first_sent_at >= confirm_within
    ):
        state = replace(
            state,
            refused=StopRefusal(
                fault=Fault.UNCONFIRMED,
                action_id=sent.action_id,
                detail=f"not confirmed within {confirm_within:g} s"
                f" ({state.attempts} sent, paused {state.reported})",
            ),
        )
    if not state.confirmed and online and now - state.sent_at >= resend_after:
        cmd = Command(pause=pause, action_id=sent.action_id, resend=True)
        return replace(state, sent_at=now, attempts=state.attempts + 1), cmd
    return state, None
