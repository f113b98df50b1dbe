"""The interface for a physical robot's driver, safe by construction, and the ``dryrun`` driver.

A real robot's driver subclasses :class:`PhysicalDriver` and implements three methods that talk
to its controller::

    class MyRobotDriver(PhysicalDriver):
        name = "myrobot"

        def send_trajectory(self, points: list[TrajectoryPoint]) -> None:
            self.bus.write(encode(points))      # already clipped: positions and speeds

        def stop_motion(self) -> None:
            self.bus.write(STOP)                # halt now, hold position

        def close(self) -> None:
            self.bus.close()

then registers it in ``services/actuation/drivers/__init__.py`` and is chosen with
``actuation.driver``. Everything else is done here, before anything reaches the subclass:

* a behaviour becomes a trajectory of keyframes: the emotion's expression (``physical.expressions``),
  the gesture's keyframes (``physical.poses``, stretched to the gesture's duration), and for
  ``point`` the head turned to the board cell;
* every target is **clipped** to its joint's ``[min, max]``, then every step is clipped so the
  joint never moves faster than ``max_speed`` from where it was (the robot keeps its timing and
  falls short of an unsafe target instead of rushing to it);
* what was **actually sent** is returned (it is published in the ``started`` report as ``sent``,
  with each changed value as ``clipped: {"joint@t": [requested, sent]}``) and kept in
  :attr:`PhysicalDriver.history`.

Joint positions are in the joint's own unit (degrees for the default upper-body humanoid) and
times in seconds from the start of the behaviour, at real time (time scale 1).
"""

from __future__ import annotations

import logging
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from common.config import ConfigError
from services.actuation.drivers.base import DriverContext, Performance, Sent

log = logging.getLogger(__name__)

HISTORY = 200
"""How many sent commands :attr:`PhysicalDriver.history` keeps."""


@dataclass(frozen=True)
class TrajectoryPoint:
    """Joint targets to reach at ``t`` seconds after the start (only the joints that move)."""

    t: float
    joints: dict[str, float]

    def as_data(self) -> dict[str, float]:
        """Plain data: ``{"t": ..., joint: position, ...}``."""
        return {"t": round(self.t, 3), **{k: round(v, 3) for k, v in self.joints.items()}}


@dataclass(frozen=True)
class _Motion:
    """A trajectory sent at ``start_s`` (the driver's clock) from ``from_pose``."""

    start_s: float
    from_pose: dict[str, float]
    points: list[TrajectoryPoint]

    def pose_at(self, t: float, final: dict[str, float]) -> dict[str, float]:
        """The commanded position of every joint ``t`` trajectory seconds after the start."""
        pose = dict(final)
        for j, start in self.from_pose.items():
            prev_t, prev_v = 0.0, start
            for p in self.points:
                if j not in p.joints:
                    continue
                if t < p.t:
                    frac = max(0.0, (t - prev_t) / (p.t - prev_t)) if p.t > prev_t else 1.0
                    pose[j] = prev_v + (p.joints[j] - prev_v) * frac
                    break
                prev_t, prev_v = p.t, p.joints[j]
        return pose


class PhysicalDriver(ABC):
    """Base of every physical robot's driver: plans, clips and records; subclasses only send."""

    name = "physical"

    def __init__(self, ctx: DriverContext) -> None:
        """Check the configured poses against the joints.

        Args:
            ctx: The driver context (``settings.physical`` holds joints, poses, expressions).

        Raises:
            ConfigError: for a pose or expression naming an unknown joint.
        """
        self.cfg = ctx.settings.physical
        self.joints = self.cfg.joints
        for what, frames in [*(("pose " + g, kfs) for g, kfs in self.cfg.poses.items()),
                             *(("expression " + e, [kf]) for e, kf in self.cfg.expressions.items())]:
            for kf in frames:
                unknown = sorted(set(kf) - set(self.joints) - {"t"})
                if unknown:
                    raise ConfigError(f"physical {what} names unknown joints {unknown}; joints: {sorted(self.joints)}")
        self.animates = "jaw" in self.joints
        self.pose: dict[str, float] = {j: lim.rest for j, lim in self.joints.items()}
        self.history: deque[Sent] = deque(maxlen=HISTORY)
        # The joints a gesture moves and an interrupted one brings back to rest: not the face,
        # which keeps the emotion's expression between behaviours, nor the jaw (the speech's).
        face = {j for kf in self.cfg.expressions.values() for j in kf} | {"jaw"}
        self.body = [j for j in self.joints if j not in face]
        self.time_scale = ctx.time_scale
        self.now: Callable[[], float] = time.monotonic  # wall seconds (tests set it)
        self._motion: _Motion | None = None

    # -- to implement ------------------------------------------------------------------------
    @abstractmethod
    def send_trajectory(self, points: list[TrajectoryPoint]) -> None:
        """Send a clipped trajectory to the robot's controller; return without waiting for it."""

    @abstractmethod
    def stop_motion(self) -> None:
        """Stop every joint now and hold position."""

    @abstractmethod
    def close(self) -> None:
        """Release the connection to the robot."""

    # -- the driver interface ----------------------------------------------------------------
    def perform(self, act: Performance) -> Sent:
        """Plan the behaviour's motion, clip it, send it; returns what was sent.

        If the previous gesture was cut short, this one starts from where that one had brought
        the robot, so its steps are clipped to the joints' speeds from there.
        """
        self.pose = self._pose_now()
        planned = self.plan(act)
        start = dict(self.pose)
        points, clipped = self.clip(planned)
        began = self.now()
        try:
            self.send_trajectory(points)
        except Exception:
            # The controller may have taken none of it, or some: hold where the robot is, and
            # plan the next gesture from the pose it had (never from one it never reached).
            self._motion = None
            try:
                self.stop_motion()
            except Exception:  # noqa: BLE001 - the send's error is the one to report
                log.exception("stopping the robot after a failed send failed too")
            raise
        self._motion = _Motion(began, start, points)
        sent = Sent({"expression": act.emotion, "gesture": act.gesture, "gesture_s": act.gesture_s,
                     "trajectory": [p.as_data() for p in points]}, clipped)
        self.history.append(sent)
        if clipped:
            log.warning("%s: clipped %s", act.command_id, ", ".join(sorted(clipped)))
        return sent

    def speak(self, mouth: float) -> None:
        """Open the jaw with the speech, if the robot has one."""
        lim = self.joints.get("jaw")
        if lim is not None:
            points, _ = self.clip([TrajectoryPoint(0.1, {"jaw": lim.min + (lim.max - lim.min) * mouth})])
            self.send_trajectory(points)

    def rest(self) -> None:
        """Close the jaw, and bring the body back to rest wherever it is.

        A gesture that ran to its end at full speed already rests (its keyframes end there).
        One cut short, one its joints were too slow to finish (clipped), and a body held by a
        halt return from where they are, each joint at 90 % of its top speed.
        """
        if "jaw" in self.joints:
            points, _ = self.clip([TrajectoryPoint(0.1, {"jaw": self.joints["jaw"].rest})])
            self.send_trajectory(points)
        now = self.now()
        self.pose = self._pose_now()
        away = {j: abs(self.pose[j] - self.joints[j].rest) for j in self.body}
        back = {j: self.joints[j].rest for j, d in away.items() if d > 1e-6}
        if not back:
            self._motion = None
            return
        t = max(away[j] / (0.9 * self.joints[j].max_speed) for j in back)
        start = dict(self.pose)
        points, _ = self.clip([TrajectoryPoint(t, back)])
        self._motion = _Motion(now, start, points)
        self.send_trajectory(points)

    def halt(self) -> None:
        """Stop all motion now and hold; the next command starts from where the robot stopped."""
        self.pose = self._pose_now()
        self._motion = None
        self.stop_motion()
        self.history.append(Sent({"halt": True}))

    def _pose_now(self) -> dict[str, float]:
        """Where the gesture being performed has brought each joint by now (as commanded)."""
        motion = self._motion
        if motion is None:
            return dict(self.pose)
        return motion.pose_at((self.now() - motion.start_s) * self.time_scale, self.pose)

    # -- planning and limits -----------------------------------------------------------------
    def plan(self, act: Performance) -> list[TrajectoryPoint]:
        """Keyframes for ``act`` before any limit is applied."""
        points = [TrajectoryPoint(self.cfg.expression_s, dict(self.cfg.expressions.get(act.emotion, {})))]
        frames = self.cfg.poses.get(act.gesture, [])
        span = max((kf.get("t", 0.0) for kf in frames), default=0.0)
        stretch = act.gesture_s / span if span > 0 and act.gesture_s > 0 else 1.0
        for kf in frames:
            points.append(TrajectoryPoint(kf.get("t", 0.0) * stretch, {k: v for k, v in kf.items() if k != "t"}))
        if act.gesture == "point" and act.cell is not None:
            row, col = divmod(act.cell, 4)
            (p0, p1), (t0, t1) = self.cfg.board_pan_deg, self.cfg.board_tilt_deg
            look = {"head_pan": p0 + (p1 - p0) * col / 3, "head_tilt": t0 + (t1 - t0) * row / 3}
            points.append(TrajectoryPoint(self.cfg.look_s, {k: v for k, v in look.items() if k in self.joints}))
            end = max(act.gesture_s, 2 * self.cfg.look_s)
            points.append(TrajectoryPoint(end, {k: self.joints[k].rest for k in look if k in self.joints}))
        points.sort(key=lambda p: p.t)
        return _merge(points)

    def clip(self, points: list[TrajectoryPoint]) -> tuple[list[TrajectoryPoint], dict[str, list[float]]]:
        """Clip positions to each joint's range and steps to its top speed, from the current pose.

        Returns:
            The trajectory as it will be sent, and ``{"joint@t": [requested, sent]}`` for every
            value that changed. Joints the robot does not have are dropped (configured poses
            are checked against the joints when the driver is built).
        """
        pose = dict(self.pose)
        last_t = {j: 0.0 for j in pose}
        out: list[TrajectoryPoint] = []
        clipped: dict[str, list[float]] = {}
        for p in points:
            joints: dict[str, float] = {}
            for j, want in p.joints.items():
                lim = self.joints.get(j)
                if lim is None:
                    continue
                target = min(lim.max, max(lim.min, want))
                dt = max(0.0, p.t - last_t[j])
                step = lim.max_speed * dt
                target = min(pose[j] + step, max(pose[j] - step, target))
                if abs(target - want) > 1e-9:
                    clipped[f"{j}@{p.t:.2f}s"] = [round(float(want), 3), round(float(target), 3)]
                joints[j] = target
                pose[j] = target
                last_t[j] = p.t
            if joints:
                out.append(TrajectoryPoint(p.t, joints))
        self.pose = pose
        return out, clipped


def _merge(points: list[TrajectoryPoint]) -> list[TrajectoryPoint]:
    merged: list[TrajectoryPoint] = []
    for p in points:
        if merged and abs(merged[-1].t - p.t) < 1e-9:
            merged[-1] = TrajectoryPoint(p.t, {**merged[-1].joints, **p.joints})
        else:
            merged.append(p)
    return merged


class DryRunDriver(PhysicalDriver):
    """``dryrun``: the physical-robot path (planning, limits, records) with a log for a robot.

    Use it to check a robot's joint limits and gestures without the robot: every trajectory is
    logged and kept in :attr:`sent_trajectories`.
    """

    name = "dryrun"

    def __init__(self, ctx: DriverContext) -> None:
        """Args:
        ctx: The driver context.
        """
        super().__init__(ctx)
        self.sent_trajectories: deque[list[TrajectoryPoint]] = deque(maxlen=HISTORY)
        self.stops = 0

    def send_trajectory(self, points: list[TrajectoryPoint]) -> None:
        """Log the trajectory."""
        self.sent_trajectories.append(points)
        log.info("dryrun trajectory %s", [p.as_data() for p in points])

    def stop_motion(self) -> None:
        """Log the stop."""
        self.stops += 1
        log.info("dryrun stop")

    def close(self) -> None:
        """Nothing to release."""
