"""The physical-robot driver interface: every command clipped to the joint limits, and recorded."""

from __future__ import annotations

import pytest

from common.config import ConfigError
from services.actuation.config import ActuationSettings, JointLimit, PhysicalSettings
from services.actuation.drivers.base import DriverContext, Performance
from services.actuation.drivers.physical import DryRunDriver
from tests.unit.actuation.conftest import cmd


def driver(tmp_path, **physical) -> DryRunDriver:
    s = ActuationSettings(physical=PhysicalSettings(**physical))
    return DryRunDriver(DriverContext(settings=s, out_dir=tmp_path))


def act(gesture: str = "none", emotion: str = "neutral", gesture_s: float = 1.0, cell: int | None = None) -> Performance:
    return Performance("c1", "b", "text", emotion, gesture, gesture_s, cell)


def test_targets_outside_a_joints_range_are_clipped_and_reported(tmp_path) -> None:
    d = driver(tmp_path, joints={"arm": JointLimit(min=0, max=90, max_speed=1000)},
               poses={"reach": [{"t": 0.5, "arm": 150}, {"t": 1.0, "arm": -20}]}, expressions={})
    sent = d.perform(act("reach"))
    assert [p.joints for p in d.sent_trajectories[-1]] == [{"arm": 90}, {"arm": 0}]
    assert sent.clipped == {"arm@0.50s": [150.0, 90.0], "arm@1.00s": [-20.0, 0.0]}
    assert sent.values["trajectory"] == [{"t": 0.5, "arm": 90.0}, {"t": 1.0, "arm": 0.0}]
    assert d.history[-1] is sent


def test_steps_faster_than_a_joints_top_speed_are_cut_short(tmp_path) -> None:
    d = driver(tmp_path, joints={"head": JointLimit(min=-90, max=90, max_speed=50)},
               poses={"turn": [{"t": 0.4, "head": 60}, {"t": 1.4, "head": 60}]}, expressions={})
    sent = d.perform(act("turn", gesture_s=1.4))
    assert [round(p.joints["head"], 6) for p in d.sent_trajectories[-1]] == [20.0, 60.0]
    assert sent.clipped == {"head@0.40s": [60.0, 20.0]}


@pytest.mark.parametrize("cell", [0, 3, 12, 15])  # pointing at each corner of the board
def test_every_default_gesture_fits_the_default_limits_and_ends_at_rest(tmp_path, cell: int) -> None:
    # The clip would keep any trajectory within the limits, so what is checked is that the
    # defaults never need it: nothing clipped, in any order of gestures and emotions.
    d = driver(tmp_path)
    clock = [0.0]
    d.now = lambda: clock[0]
    s = ActuationSettings()
    rest = {j: lim.rest for j, lim in s.physical.joints.items()}
    face = {"brows", "mouth_corners"}
    for emotion in ("happy", "sad", "neutral", "happy"):
        for g, secs in s.gestures.items():
            clock[0] += 10.0  # each gesture runs to its end
            sent = d.perform(act(g, emotion, secs, cell=cell if g == "point" else None))
            assert sent.clipped == {}, (g, emotion)
            body = {j: v for j, v in d.pose.items() if j not in face}
            assert body == pytest.approx({j: v for j, v in rest.items() if j not in face}), (g, emotion)
    for frames in s.physical.poses.values():  # and the keyframes themselves are within range
        for kf in frames:
            for j, v in kf.items():
                if j != "t":
                    assert s.physical.joints[j].min <= v <= s.physical.joints[j].max


def test_pointing_turns_the_head_towards_the_cell(tmp_path) -> None:
    d = driver(tmp_path)
    d.perform(act("point", cell=0))  # A1: far left, far row
    left = [p.joints for p in d.sent_trajectories[-1] if "head_pan" in p.joints][0]
    d.perform(act("point", cell=15))  # D4: near right
    right = [p.joints for p in d.sent_trajectories[-1] if "head_pan" in p.joints][0]
    assert left["head_pan"] < 0 < right["head_pan"]
    assert right["head_tilt"] < left["head_tilt"]


def test_gesture_keyframes_stretch_to_the_gesture_duration(tmp_path) -> None:
    d = driver(tmp_path)
    d.perform(act("nod", gesture_s=1.6))  # configured nod: keyframes over 0.8 s
    assert max(p.t for p in d.sent_trajectories[-1]) == pytest.approx(1.6)


def test_a_pose_naming_an_unknown_joint_is_a_config_error(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"pose wiggle names unknown joints \['tail'\]"):
        driver(tmp_path, poses={"wiggle": [{"t": 0.5, "tail": 10}]})


def test_halt_stops_motion_and_is_recorded(tmp_path) -> None:
    d = driver(tmp_path)
    d.halt()
    assert d.stops == 1 and d.history[-1].values == {"halt": True}


def test_the_dryrun_driver_reports_what_was_sent_in_the_started_report(rig_factory) -> None:
    rig = rig_factory(time_scale=1000, driver="dryrun")
    rig.send(cmd("a", "Try the card at B2.", emotion="happy", gesture="point", cell=5))
    started = rig.pump_until(lambda: rig.status("a", "started"))
    assert started.sent["driver"] == "dryrun" and started.sent["gesture"] == "point"
    traj = started.sent["trajectory"]
    assert traj[0] == {"t": 0.45, "brows": 0.5, "mouth_corners": 0.8}
    assert any("head_pan" in p for p in traj)


def waving(tmp_path) -> tuple[DryRunDriver, list[float], ActuationSettings]:
    """A driver on a clock the test moves, just sent the default wave (shoulder to 80 deg by 1.0 s)."""
    d = driver(tmp_path)
    clock = [100.0]
    d.now = lambda: clock[0]
    s = ActuationSettings()
    d.perform(act("wave", gesture_s=s.gestures["wave"]))
    return d, clock, s


def test_a_gesture_cut_short_returns_to_rest_from_where_it_was_within_the_speed_limits(tmp_path) -> None:
    d, clock, s = waving(tmp_path)
    clock[0] += 0.5  # cut short halfway up
    d.rest()
    back = d.sent_trajectories[-1]
    assert len(back) == 1  # one step home
    shoulder = s.physical.joints["right_shoulder"]
    assert back[0].joints["right_shoulder"] == shoulder.rest
    assert back[0].t == pytest.approx(40.0 / (0.9 * shoulder.max_speed))  # from 40 deg, at 90 % of top speed
    assert d.pose["right_shoulder"] == shoulder.rest
    clock[0] += 10.0
    d.rest()  # already at rest: nothing more is sent
    assert d.sent_trajectories[-1] is back


def test_after_a_halt_the_next_gesture_starts_from_where_the_robot_stopped(tmp_path) -> None:
    d, clock, s = waving(tmp_path)
    clock[0] += 0.5
    d.halt()
    assert d.pose["right_shoulder"] == pytest.approx(40.0)  # held where it stopped
    sent = d.perform(act("nod", gesture_s=s.gestures["nod"]))
    assert sent.clipped == {}  # the nod does not move the arm...
    assert d.pose["right_shoulder"] == pytest.approx(40.0)  # ...which is still up, and known to be


def test_a_gesture_its_joints_were_too_slow_to_finish_is_brought_back_to_rest(tmp_path) -> None:
    from services.actuation.config import _default_joints

    joints = _default_joints()
    joints["right_shoulder"] = JointLimit(min=-30, max=150, max_speed=40)  # a slower robot's shoulder
    d = driver(tmp_path, joints=joints)
    clock = [100.0]
    d.now = lambda: clock[0]
    s = ActuationSettings()
    sent = d.perform(act("wave", gesture_s=s.gestures["wave"]))
    assert sent.clipped  # the shoulder could not follow: the wave ends away from rest
    clock[0] += 30.0  # long over
    d.rest()
    back = d.sent_trajectories[-1]
    assert back[-1].joints.get("right_shoulder") == joints["right_shoulder"].rest
    clock[0] += 30.0
    assert d._pose_now()["right_shoulder"] == joints["right_shoulder"].rest


def test_after_a_halt_the_body_returns_to_rest_when_the_next_behaviour_ends(tmp_path) -> None:
    d, clock, s = waving(tmp_path)
    clock[0] += 0.5
    d.halt()  # held where it stopped, as an emergency stop must
    assert d.pose["right_shoulder"] == pytest.approx(40.0)
    d.perform(act("none", gesture_s=0.0))  # a line with no gesture
    clock[0] += 3.0
    d.rest()  # its end: the arm comes down
    clock[0] += 10.0
    assert d._pose_now()["right_shoulder"] == s.physical.joints["right_shoulder"].rest


def test_a_gesture_the_controller_refused_leaves_no_phantom_pose_to_plan_the_next_from(tmp_path) -> None:
    d = driver(tmp_path, joints={"arm": JointLimit(min=0, max=180, max_speed=90)},
               poses={"wave": [{"t": 0.5, "arm": 45}, {"t": 1.0, "arm": 0}]}, expressions={})
    clock = [0.0]
    d.now = lambda: clock[0]
    real_send, stops = d.send_trajectory, []
    d.stop_motion = lambda: stops.append(clock[0])  # type: ignore[method-assign]

    def refuse(points):  # noqa: ANN001, ANN202
        raise ConnectionError("controller: trajectory rejected")

    d.send_trajectory = refuse  # type: ignore[method-assign]
    with pytest.raises(ConnectionError):
        d.perform(act("wave"))
    assert stops == [0.0]  # held where it is
    d.send_trajectory = real_send  # type: ignore[method-assign]
    clock[0] = 0.4
    d.perform(act("wave"))
    first = d.sent_trajectories[-1][0]
    assert first.joints["arm"] / first.t <= 90 + 1e-6  # from rest, within the arm's top speed
