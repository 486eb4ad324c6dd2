"""The mission coordinator: the paper's sequence, and every way it must stop instead."""

from __future__ import annotations

import pytest

from host.room.coordinator import (
    AT_BASE,
    AT_BEDSIDE,
    BASE,
    BEDSIDE,
    FAULT,
    STOPPED,
    TO_BASE,
    TO_BEDSIDE,
    Action,
    Coordinator,
)


def go(target: str) -> list[Action]:
    return [Action("go", target=target, reason=ANY)]


class _Any(str):
    def __eq__(self, other: object) -> bool:
        return True

    __hash__ = str.__hash__


ANY = _Any("")


def test_the_papers_sequence() -> None:
    c = Coordinator()
    assert c.on_bed("lying", 0.0) == []
    assert c.on_bed("sat_up", 10.0) == go(BEDSIDE)
    assert c.state == TO_BEDSIDE
    assert c.on_door(closed=False, by_person=True, t=14.0) == []  # opening it does nothing
    assert c.on_robot("arrived", 15.0) == []
    assert c.state == AT_BEDSIDE
    assert c.on_door(closed=True, by_person=True, t=30.0) == go(BASE)
    assert c.state == TO_BASE
    assert c.on_robot("arrived", 36.0) == []
    assert c.state == AT_BASE
    assert c.on_bed("lay_down", 40.0) == []
    assert [(h.old, h.new) for h in c.history] == [
        (AT_BASE, TO_BEDSIDE), (TO_BEDSIDE, AT_BEDSIDE), (AT_BEDSIDE, TO_BASE), (TO_BASE, AT_BASE)
    ]  # fmt: skip


def test_a_door_closed_by_a_command_is_not_the_person_being_done() -> None:
    c = Coordinator()
    c.on_bed("sat_up", 0.0)
    c.on_robot("arrived", 5.0)
    assert c.on_door(closed=True, by_person=False, t=6.0) == []
    assert c.state == AT_BEDSIDE


@pytest.mark.parametrize("event", ["bed_exit_imminent", "out_of_bed"])
def test_person_getting_up_stops_the_base_until_back_and_calm(event: str) -> None:
    c = Coordinator(calm_s=5.0)
    c.on_bed("sat_up", 0.0)
    assert c.on_bed(event, 2.0) == [Action("stop", reason="PERSON_NEAR")]
    assert (c.state, c.reason) == (STOPPED, "PERSON_NEAR")
    assert c.tick(30.0) == []  # still out of bed: stays stopped however long
    assert c.on_bed("in_bed", 31.0) == []
    assert c.tick(35.0) == []  # not calm for 5 s yet
    assert c.tick(36.5) == go(BEDSIDE)
    assert c.state == TO_BEDSIDE


def test_sitting_up_while_it_goes_back_turns_it_round() -> None:
    c = Coordinator()
    c.on_bed("sat_up", 0.0)
    c.on_robot("arrived", 5.0)
    c.on_door(closed=True, by_person=True, t=10.0)
    assert c.state == TO_BASE
    assert c.on_bed("sat_up", 12.0) == go(BEDSIDE)


def test_pose_or_link_lost_stops_and_resumes_only_when_all_are_back() -> None:
    c = Coordinator()
    c.on_bed("sat_up", 0.0)
    assert c.on_robot("pose_lost", 1.0) == [Action("stop", reason="POSE_LOST")]
    assert c.on_robot("link_lost", 1.5) == []
    assert c.on_robot("pose_ok", 2.0) == []  # the link is still down
    assert c.state == STOPPED
    assert c.on_robot("link_ok", 3.0) == go(BEDSIDE)


def test_no_path_retries_every_replan_s() -> None:
    c = Coordinator(replan_s=2.0)
    c.on_bed("sat_up", 0.0)
    assert c.on_robot("no_path", 0.1) == [Action("stop", reason="OBSTACLE")]
    assert c.tick(1.0) == []
    assert c.tick(2.2) == go(BEDSIDE)
    assert c.on_robot("no_path", 2.3) == [Action("stop", reason="OBSTACLE")]
    assert c.tick(4.4) == go(BEDSIDE)


def test_fault_stops_everything_until_reset() -> None:
    c = Coordinator()
    c.on_bed("sat_up", 0.0)
    assert c.on_robot("fault", 1.0) == [Action("stop", reason="FAULT")]
    assert c.state == FAULT
    assert c.on_bed("sat_up", 2.0) == []
    assert c.on_robot("pose_ok", 2.0) == []
    assert c.tick(100.0) == []
    c.reset(101.0)
    assert c.state == STOPPED
    assert c.on_bed("sat_up", 102.0) == go(BEDSIDE)


def test_a_trip_asked_for_while_held_waits_for_the_hold() -> None:
    c = Coordinator()
    c.on_robot("pose_lost", 0.0)  # at the base, nothing moving: nothing to stop
    assert c.state == AT_BASE
    assert c.on_bed("sat_up", 1.0) == []
    assert (c.state, c.target) == (STOPPED, BEDSIDE)
    assert c.on_robot("pose_ok", 2.0) == go(BEDSIDE)


def test_unknown_report_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown robot report 'bumped'"):
        Coordinator().on_robot("bumped", 0.0)


# ---- issue 13: dispatch on the onset of a sit-up, call back if the person lies down again -------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from host.room.coordinator import (  # noqa: E402
    STATES,
    BedExitImminent,
    CoordinatorError,
    DoorChanged,
    LayDown,
    OutOfBed,
    Reset,
    RobotReport,
    SatUp,
    SittingUpCancelled,
    SittingUpSide,
    SittingUpStarted,
    Tick,
    bed_event,
)


def test_the_onset_sends_it_and_the_sit_up_confirms_it() -> None:
    c = Coordinator()
    assert c.send(SittingUpStarted(10.0, 0.8, "right")) == [
        Action("go", BEDSIDE, "the person is sitting up", "right")
    ]
    assert (c.state, c.tentative, c.side) == (TO_BEDSIDE, True, "right")
    assert c.send(SatUp(11.5, "right")) == []
    assert (c.state, c.tentative) == (TO_BEDSIDE, False)
    assert c.send(Tick(30.0)) == []  # confirmed: no call-back however long it takes
    assert c.send(RobotReport(31.0, "arrived")) == []
    assert c.state == AT_BEDSIDE


@pytest.mark.parametrize("back", [LayDown(12.0), SittingUpCancelled(12.0)])
def test_lying_back_down_instead_calls_it_back_stop_then_base(back) -> None:
    c = Coordinator()
    c.send(SittingUpStarted(10.0, 0.9, "left"))
    assert c.send(back) == [
        Action("stop", reason="HOST"),
        Action("go", BASE, "the person lay back down"),
    ]
    assert (c.state, c.tentative) == (TO_BASE, False)
    assert c.send(RobotReport(20.0, "arrived")) == []
    assert c.state == AT_BASE


def test_an_onset_nothing_confirms_is_called_back_after_confirm_s() -> None:
    c = Coordinator(confirm_s=10.0)
    c.send(SittingUpStarted(10.0, 0.9, "left"))
    assert c.send(Tick(19.9)) == []
    assert c.send(Tick(20.0)) == [
        Action("stop", reason="HOST"),
        Action("go", BASE, "no sit-up followed its onset"),
    ]


def test_arrived_on_a_tentative_trip_and_then_lay_down_goes_home_without_a_stop() -> None:
    c = Coordinator(confirm_s=60.0)
    c.send(SittingUpStarted(10.0, 0.9, "right"))
    c.send(RobotReport(14.0, "arrived"))
    assert c.state == AT_BEDSIDE
    assert c.send(LayDown(16.0)) == [Action("go", BASE, "the person lay back down")]


def test_a_weak_onset_or_onsets_switched_off_wait_for_the_sit_up() -> None:
    c = Coordinator(onset_confidence=0.5)
    assert c.send(SittingUpStarted(10.0, 0.3, "right")) == []
    assert c.state == AT_BASE
    c = Coordinator(dispatch_on_onset=False)
    assert c.send(SittingUpStarted(10.0, 1.0, "right")) == []
    assert c.send(SatUp(11.0, "right")) == [Action("go", BEDSIDE, "the person sat up", "right")]
    assert not c.tentative


def test_the_sit_up_on_the_other_side_replans_to_that_side() -> None:
    c = Coordinator()
    c.send(SittingUpStarted(10.0, 0.9, "left"))
    assert c.send(SatUp(11.0, "right")) == [
        Action("go", BEDSIDE, "the person sat up on the other side", "right")
    ]
    assert (c.state, c.side) == (TO_BEDSIDE, "right")


def test_the_onsets_side_corrected_on_the_way_sends_the_trip_there() -> None:
    """The onset went with the side the bed guessed; a clearer lean says the other one: the
    trip goes there, and the sit-up on that side confirms it without another go."""
    c = Coordinator()
    assert c.send(SittingUpStarted(10.0, 0.9, "left")) == [
        Action("go", BEDSIDE, "the person is sitting up", "left")
    ]
    assert c.send(SittingUpSide(10.4, "right")) == [
        Action("go", BEDSIDE, "the person leans towards the other side", "right")
    ]
    assert (c.state, c.side, c.tentative) == (TO_BEDSIDE, "right", True)
    assert c.send(SatUp(12.0, "right")) == []
    assert (c.state, c.side, c.tentative) == (TO_BEDSIDE, "right", False)


def test_a_side_correction_without_a_tentative_trip_sends_nothing() -> None:
    c = Coordinator()
    assert c.send(SittingUpSide(10.0, "right")) == []  # no onset trip: nothing to correct
    assert c.state == AT_BASE
    c.send(SittingUpStarted(11.0, 0.9, "right"))
    assert c.send(SittingUpSide(11.3, "right")) == []  # the side it already goes to
    c.send(BedExitImminent(11.5))
    assert c.state == STOPPED
    assert c.send(SittingUpSide(11.6, "left")) == []  # held: it goes there when it goes on
    assert c.side == "left"
    assert bed_event("sitting_up_side", 12.0, side="left") == SittingUpSide(12.0, "left")
    with pytest.raises(CoordinatorError):
        bed_event("sitting_up_side", 12.0, side="up")


def test_a_held_tentative_trip_that_is_called_back_resumes_towards_the_base() -> None:
    c = Coordinator()
    c.send(RobotReport(0.0, "pose_lost"))
    assert c.send(SittingUpStarted(10.0, 0.9, "left")) == []
    assert (c.state, c.target) == (STOPPED, BEDSIDE)
    assert c.send(LayDown(12.0)) == []
    assert c.target == BASE
    assert c.send(RobotReport(13.0, "pose_ok")) == go(BASE)


def test_a_person_getting_up_during_a_tentative_trip_stops_it() -> None:
    c = Coordinator()
    c.send(SittingUpStarted(10.0, 0.9, "left"))
    assert c.send(OutOfBed(12.0)) == [Action("stop", reason="PERSON_NEAR")]
    assert c.state == STOPPED


def test_bad_inputs_raise_with_a_reason() -> None:
    with pytest.raises(CoordinatorError) as e:
        bed_event("dozing", 0.0)
    assert "unknown bed event 'dozing'" in e.value.reason
    with pytest.raises(CoordinatorError, match="unknown side 'up'"):
        Coordinator().send(SatUp(0.0, "up"))
    with pytest.raises(CoordinatorError, match="not a coordinator event"):
        Coordinator().send("sat_up")  # type: ignore[arg-type]
    assert bed_event("sitting_up_started", 1.0, 0.7, "left") == SittingUpStarted(1.0, 0.7, "left")


EVENTS = st.one_of(
    st.builds(SittingUpStarted, st.just(0.0), st.floats(0, 1), st.sampled_from(["left", "right"])),
    st.builds(SittingUpSide, st.just(0.0), st.sampled_from(["left", "right"])),
    st.builds(SatUp, st.just(0.0), st.sampled_from(["left", "right", None])),
    st.builds(LayDown, st.just(0.0)),
    st.builds(SittingUpCancelled, st.just(0.0)),
    st.builds(OutOfBed, st.just(0.0)),
    st.builds(lambda: bed_event("in_bed", 0.0)),
    st.builds(DoorChanged, st.just(0.0), st.booleans(), st.booleans()),
    st.builds(RobotReport, st.just(0.0), st.sampled_from(
        ["arrived", "no_path", "pose_lost", "pose_ok", "link_lost", "link_ok", "fault",
         "unstuck"])),
    st.builds(Tick, st.just(0.0)),
    st.builds(Reset, st.just(0.0)),
)  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(EVENTS, st.floats(0.0, 8.0)), max_size=40))
def test_any_sequence_keeps_the_safety_invariants(seq) -> None:
    c = Coordinator()
    t = 0.0
    out_of_bed = False
    for ev, dt in seq:
        t += dt
        ev = type(ev)(t, *list(vars(ev).values())[1:])
        was, was_stuck = c.state, c.stuck
        actions = c.send(ev)
        assert c.state in STATES
        if isinstance(ev, OutOfBed):
            out_of_bed = True
        elif isinstance(ev, (SatUp, LayDown, SittingUpCancelled, SittingUpStarted, SittingUpSide)):
            out_of_bed = False
        elif type(ev).__name__ == "InBed":
            out_of_bed = False
        for a in actions:
            assert a.kind in ("go", "stop")
            if a.kind == "go":
                assert was != FAULT and c.state in (TO_BEDSIDE, TO_BASE)
                assert not out_of_bed, "never drives while the person is getting up"
                freed = isinstance(ev, Reset) or getattr(ev, "what", "") == "unstuck"
                assert not was_stuck or freed, "a stuck robot goes only when it was seen free"
        if was == FAULT and not isinstance(ev, Reset):
            assert c.state == FAULT and all(a.kind == "stop" for a in actions)


# -- requests from outside the bed (the live view, MQTT) ------------------------------------------


def test_a_call_sends_the_nightstand_and_home_brings_it_back_stopping_first():
    from host.room.coordinator import Requested

    c = Coordinator()
    acts = c.send(Requested(1.0, "call", "web"))
    assert [(a.kind, a.target) for a in acts] == [("go", "bedside")]
    assert c.state == "TO_BEDSIDE" and c.reason == "web asked for it"
    acts = c.send(Requested(2.0, "home", "mqtt user carer"))
    assert [(a.kind, a.target) for a in acts] == [("stop", ""), ("go", "base")]
    assert c.state == "TO_BASE"
    assert c.refusal("home").startswith("already TO_BASE")
    assert c.send(Requested(3.0, "home", "web")) == []


def test_a_request_is_held_like_any_trip_and_refused_in_fault():
    from host.room.coordinator import Requested

    c = Coordinator(calm_s=5.0)
    c.on_bed("out_of_bed", 0.0)
    assert c.send(Requested(1.0, "call", "web")) == []
    assert c.state == "STOPPED" and c.target == "bedside"  # the person is up: held
    c.on_robot("fault", 2.0)
    assert "FAULT" in c.refusal("call") and "reset" in c.refusal("call")
    assert c.send(Requested(3.0, "home", "web")) == []
    assert c.state == "FAULT"
    with pytest.raises(CoordinatorError, match="unknown request 'dance'"):
        c.send(Requested(4.0, "dance", "web"))


# -- a robot no plan leaves from: held STUCK, not a loop ------------------------------------------


def _stuck_at(c: Coordinator, where=(1.0, 1.0), t0: float = 0.1) -> float:
    """Drive `c` (on its way home) through stuck_after failed plans from `where`; the time."""
    from host.room.coordinator import RobotReport

    t = t0
    for k in range(c.stuck_after):
        out = c.send(RobotReport(t, "no_path", where, "the robot needs 0.40 m"))
        if k == 0:
            assert out == [Action("stop", reason="OBSTACLE")]
        if k < c.stuck_after - 1:
            t += c.replan_s + 0.1
            assert c.tick(t) == go(BASE)
    return t


def test_repeated_no_path_from_one_place_is_held_stuck_with_a_reason_and_no_more_tries() -> None:
    """The fault seen end to end: the restarted room gateway's every plan was refused and the
    mission went STOPPED -> TO_BASE -> STOPPED for ever.  Now the third failure from one place
    is STUCK: STOPPED, a reason a caregiver can act on, and no further trip however long."""
    from host.room.coordinator import STUCK_REASON

    c = Coordinator(replan_s=2.0)
    c.state, c.target = STOPPED, BASE  # restarted during a trip home (app.py restores this)
    assert c.tick(0.0) == go(BASE)
    t = _stuck_at(c, (1.94, 3.10))
    assert c.stuck and c.state == STOPPED and c.target == BASE
    assert c.reason.startswith(STUCK_REASON + " at (1.94, 3.10): 3 plans in a row found no way")
    assert "the robot needs 0.40 m" in c.reason
    assert c.reason.endswith("move it by hand or clear the way")
    n = len(c.history)
    for k in range(1, 200):  # ten minutes of ticks
        assert c.tick(t + 3.0 * k) == []
    assert len(c.history) == n and c.state == STOPPED
    # a sit-up or a request while stuck neither moves it nor hides why
    assert c.on_bed("sat_up", t + 700) == []
    assert c.reason.startswith(STUCK_REASON) and c.target == BEDSIDE
    assert c.refusal("call").startswith("already STOPPED (robot stuck")


def test_a_stuck_robot_goes_on_by_itself_when_seen_free_and_is_stuck_again_at_once_if_not() -> None:
    from host.room.coordinator import RobotReport

    c = Coordinator(replan_s=2.0)
    c.state, c.target = STOPPED, BASE
    c.tick(0.0)
    t = _stuck_at(c, (1.94, 3.10))
    assert c.send(RobotReport(t + 1, "unstuck")) == go(BASE)
    assert not c.stuck and c.state == TO_BASE
    # the way had not cleared after all: one more failure from there is STUCK again, no retries
    assert c.send(RobotReport(t + 2, "no_path", (1.95, 3.10))) == [
        Action("stop", reason="OBSTACLE")
    ]
    assert c.stuck and c.tick(t + 10) == []
    # moved by hand: the next failure counts afresh from the new place
    assert c.send(RobotReport(t + 11, "unstuck")) == go(BASE)
    assert c.send(RobotReport(t + 12, "no_path", (3.0, 1.0))) == [Action("stop", reason="OBSTACLE")]
    assert not c.stuck and c.tick(t + 15) == go(BASE)


def test_failures_from_different_places_are_no_stuck_and_arrival_or_reset_forget_them() -> None:
    from host.room.coordinator import RobotReport

    c = Coordinator(replan_s=2.0)
    c.on_bed("sat_up", 0.0)
    t = 0.0
    for k in range(6):  # blocked now and then on a trip that makes progress
        t += 3.0
        assert c.send(RobotReport(t, "no_path", (0.5 + 0.3 * k, 1.0))) != []
        assert not c.stuck
        assert c.tick(t + 2.5) == go(BEDSIDE)
    c.on_robot("arrived", t + 3)
    c.on_door(True, True, t + 4)
    for k in range(c.stuck_after - 1):
        c.send(RobotReport(t + 5 + 3 * k, "no_path", (1.0, 1.0)))
        c.tick(t + 7.5 + 3 * k)
    assert not c.stuck
    c.reset(t + 20)
    assert not c.stuck
    c.on_bed("sat_up", t + 21)
    for k in range(c.stuck_after - 1):  # the count before the reset is forgotten
        c.send(RobotReport(t + 22 + 3 * k, "no_path", (1.0, 1.0)))
        c.tick(t + 24.5 + 3 * k)
    assert not c.stuck
    # unstuck when not stuck changes nothing
    assert c.send(RobotReport(t + 40, "unstuck")) == []
