"""A fake :class:`~services.deliberation.service.DeliberationService` for driving one
:class:`~services.deliberation.brain.RobotBrain` in unit tests.

Timers are kept, not run (a test fires them), what the brain publishes is recorded, and the
store and the policy's per-person hooks do nothing, so nothing sleeps and nothing touches a bus.
"""

from __future__ import annotations

import random
from collections import Counter
from typing import Any

from common import topics
from common.clock import WorldClock
from services.deliberation.config import DeliberationSettings
from services.deliberation.policy import RulePolicy


class Timer:
    """A timer the brain set: its delay and callback, and whether it was cancelled."""

    def __init__(self, delay: float, fn: Any) -> None:
        self.delay, self.fn, self.cancelled = delay, fn, False

    def cancel(self) -> None:
        self.cancelled = True


class SteppedClock:
    """World time that moves only when a test sets :attr:`t` (seconds)."""

    def __init__(self) -> None:
        self.t = 0.0

    def world_s(self, wall_ns: int | None = None) -> float:
        return self.t

    def wall_delay(self, world_seconds: float) -> float:
        return world_seconds


class Store:
    """Nobody is stored."""

    def load(self, user: str) -> None:
        return None

    def clear_game(self, robot: str) -> None:
        pass

    def delete(self, user: str) -> bool:
        return False


class Host:
    """What RobotBrain uses of DeliberationService, recorded.

    Args:
        clock: The world clock (default: a ``WorldClock`` at 10x).
        **settings: ``DeliberationSettings`` fields.
    """

    def __init__(self, clock: Any = None, **settings: Any) -> None:
        self.robot = "r1"
        self.settings = DeliberationSettings(**settings)
        self.clock = clock if clock is not None else WorldClock(10.0)
        self.rng = random.Random(0)
        self.rule = self.policy = RulePolicy()
        self.store = Store()
        self.counters: Counter[str] = Counter()
        self.peers_alive = {"physio@r1": True, "actuation@r1": True}
        self.watches = ("physio", "actuation")
        self.timers: list[Timer] = []
        self.published: list[tuple[str, Any]] = []

    def peer_key(self, service: str, robot: str) -> str:
        return f"{service}@{robot}"

    def call_later(self, delay: float, fn: Any) -> Timer:
        t = Timer(delay, fn)
        self.timers.append(t)
        return t

    def publish(self, topic: str, msg: Any) -> None:
        self.published.append((topic, msg))

    def commit(self, *args: Any, end: bool = False) -> int:
        return 0

    def policy_begin(self, *args: Any, **kwargs: Any) -> None:
        pass

    def policy_end(self, *args: Any) -> list:
        return []

    def policy_abandon(self, robot: str) -> None:
        pass

    def policy_rollback(self, robot: str) -> None:
        pass

    # -- test helpers --
    def settle_timers(self) -> list[Timer]:
        """The live timers that end a held round reaction."""
        return [t for t in self.timers if not t.cancelled and getattr(t.fn, "__name__", "") == "_settled"]

    def decisions(self) -> list[Any]:
        """Every decision the brain published."""
        return [m for topic, m in self.published if topic == topics.DELIB_DECISION]
