"""The phases of one ``piezonav fly`` flight and the one table of what may follow each.

A phase ends with an *event* — ``ok`` (done), ``refuse`` (the vehicle said no), ``failsafe`` (a check failed, an
exception, Ctrl-C), ``lost`` (no heartbeat: the link is gone), ``pilot`` (the vehicle left OFFBOARD/GUIDED without
our command: someone else flies it), ``vehicle`` (it disarmed or crashed by itself), ``unconfirmed`` (the vehicle
never said it landed or disarmed) — and :data:`TRANSITIONS` says which phase that event leads to. Every transition
is logged (the flight log's ``phase`` and ``event`` columns, ``--json``'s ``phases``).

What the table guarantees: from every phase after ``arm`` each event leads to ``land`` or ``disarm`` — except
``lost`` (we cannot command a vehicle we do not hear: the autopilot's own failsafe takes over, PX4
``COM_OF_LOSS_T``/``COM_OBL_RC_ACT``, ArduPilot ``FS_GCS_ENABLE``) and ``pilot`` (the pilot flies it: we stop
commanding). Nothing armed by us is left armed after a failure we can handle.
"""

from __future__ import annotations

END = "end"
#: The phases in flight order.
PHASES = ("connect", "preflight", "arm", "offboard", "takeoff", "mission", "hold", "land", "disarm")
#: The events a phase can end with.
EVENTS = ("ok", "refuse", "failsafe", "lost", "pilot", "vehicle", "unconfirmed")
_AIRBORNE = {"lost": END, "pilot": END, "vehicle": "disarm"}
#: phase → event → next phase. An event missing from a phase's row cannot happen there.
TRANSITIONS: dict[str, dict[str, str]] = {
    "connect": {"ok": "preflight", "refuse": END, "failsafe": END},
    "preflight": {"ok": "arm", "refuse": END, "failsafe": END},
    "arm": {"ok": "offboard", "refuse": "disarm", "failsafe": "disarm", "lost": END},
    "offboard": {"ok": "takeoff", "refuse": "disarm", "failsafe": "disarm", "lost": END, "vehicle": "disarm"},
    "takeoff": {"ok": "mission", "failsafe": "land", **_AIRBORNE},
    "mission": {"ok": "land", "failsafe": "hold", **_AIRBORNE},
    "hold": {"ok": "land", "failsafe": "land", **_AIRBORNE},
    "land": {"ok": "disarm", "failsafe": "land", "unconfirmed": END, "lost": END, "vehicle": "disarm"},
    "disarm": {"ok": END, "failsafe": "disarm", "unconfirmed": END, "lost": END},
}
#: How often a phase may be entered before it gives up ``unconfirmed`` (a failsafe inside ``land`` or ``disarm``
#: — a second Ctrl-C, an exception — re-enters it: the landing command is sent again; assumption: twice is enough).
MAX_ENTRIES = 3
#: The outcome of a flight by the first event that was not ``ok`` (None: every phase ended ``ok``).
OUTCOMES = {"refuse": "refused", "failsafe": "failsafe", "lost": "lost", "pilot": "pilot", "vehicle": "vehicle",
            "unconfirmed": "unconfirmed"}
#: Events that say what finally happened even after an earlier failsafe: the link lost during the hold, the pilot
#: taking over, the vehicle disarming by itself (the earlier reason is kept in the result's reason).
OVERRIDING = ("lost", "pilot", "vehicle")
#: Before ``arm`` nothing is armed: a failure there is a refusal ("not flown").
GROUNDED = ("connect", "preflight")


def next_phase(phase: str, event: str) -> str:
    """The phase ``event`` leads to from ``phase`` (:data:`TRANSITIONS`); ValueError for one the table lacks."""
    try:
        return TRANSITIONS[phase][event]
    except KeyError:
        raise ValueError(f"event = {event!r} in phase {phase!r} is invalid; allowed: "
                         f"{', '.join(TRANSITIONS.get(phase, {}))}") from None
