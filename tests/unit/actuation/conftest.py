"""An in-process rig for the actuation service: no bus, the real loop, a recorded output."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from common import topics
from common.config import CommonSettings
from common.messages.actuation import ActionStatus, FaceFrame
from common.messages.base import Envelope, Message
from common.messages.deliberation import BehaviourCommand, GameEvent, StopCommand
from services.actuation.config import ActuationConfig, ActuationSettings
from services.actuation.service import ActuationService

TIMEOUT = 15.0


def cmd(command_id: str, utterance: str = "Hello there.", emotion: str = "neutral", gesture: str = "none",
        urgent: bool = False, cell: int | None = None) -> BehaviourCommand:
    """A behaviour command with test defaults."""
    return BehaviourCommand(command_id=command_id, game_id="g1", behaviour="encourage", utterance=utterance,
                            emotion=emotion, gesture=gesture, urgent=urgent, cell=cell)  # type: ignore[arg-type]


class Rig:
    """An :class:`ActuationService` driven on this thread; what it publishes is recorded."""

    def __init__(self, tmp: Path, time_scale: float = 1000.0, **settings: Any) -> None:
        """Args:
        tmp: Scratch folder (the service's output goes here).
        time_scale: World seconds per wall second.
        settings: Overrides of :class:`ActuationSettings`.
        """
        opts = {"print_transcript": False, "audio": "wav", "output_dir": tmp / "out", **settings}
        cfg = ActuationConfig(common=CommonSettings(robot="unit", time_scale=time_scale, data_dir=tmp / "data"),
                              actuation=ActuationSettings(**opts))
        self.svc = ActuationService(cfg)
        self.svc.configure()
        self.svc.state = "active"
        self.published: list[tuple[Any, Message]] = []
        self.svc.publish = self._record  # type: ignore[method-assign]
        self.svc.on_start()
        self._seq = 0

    def _record(self, topic: Any, msg: Message, corr: str | None = None, robot: str | None = None) -> None:
        self.published.append((topic, msg))

    def _env(self, msg: Message) -> Envelope:
        self._seq += 1
        return Envelope(msg.KIND, msg.VERSION, "deliberation", self._seq, time.time_ns(), None)

    def send(self, c: BehaviourCommand) -> None:
        """Deliver a behaviour command as if from the bus."""
        self.svc.command(c, self._env(c))

    def stop(self, reason: str = "test", command_id: str | None = None) -> None:
        """Deliver a stop command (for one command only, given its id)."""
        m = StopCommand(reason=reason, command_id=command_id)
        self.svc.halt(m, self._env(m))

    def game(self, event: str) -> None:
        """Deliver a game event."""
        m = GameEvent(event=event, game_id="g1", user_id="u")  # type: ignore[arg-type]
        self.svc.game(m, self._env(m))

    def actions(self, command_id: str | None = None) -> list[ActionStatus]:
        """Every action report so far (for one command if given)."""
        return [m for t, m in self.published if t is topics.ACTUATION_ACTIONS
                and (command_id is None or m.command_id == command_id)]  # type: ignore[attr-defined]

    def statuses(self, command_id: str) -> list[str]:
        """The statuses reported for ``command_id``, in order."""
        return [a.status for a in self.actions(command_id)]

    def frames(self) -> list[FaceFrame]:
        """Every face frame so far."""
        return [m for t, m in self.published if t is topics.ACTUATION_FACE]  # type: ignore[misc]

    def status(self, command_id: str, status: str) -> ActionStatus | None:
        """The report of ``status`` for ``command_id``, if there is one."""
        return next((a for a in self.actions(command_id) if a.status == status), None)

    def pump_until(self, predicate: Callable[[], Any], timeout: float = TIMEOUT, what: str = "") -> Any:
        """Run the service loop until ``predicate()`` is truthy (bounded); return its value."""
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what or predicate}; "
                                     f"published {[(a.command_id, a.status) for a in self.actions()]}")
            self.svc.run_once(0.01)

    def ended(self, command_id: str) -> ActionStatus | None:
        """The end report of ``command_id``, if any."""
        return next((a for a in self.actions(command_id)
                     if a.status in ("completed", "interrupted", "failed", "rejected")), None)

    def idle(self) -> bool:
        """Nothing running or queued, and no live timer left."""
        live = [t for t in self.svc._timers if not t.cancelled]
        return self.svc.current is None and not self.svc.queue and not live

    def close(self) -> None:
        """Stop the service (the on_stop hook)."""
        self.svc.state = "stopping"
        self.svc.on_stop()
        self.svc.state = "stopped"


@pytest.fixture
def rig_factory(tmp_path: Path) -> Iterator[Callable[..., Rig]]:
    """Make rigs; each is stopped at the end of the test."""
    made: list[Rig] = []

    def make(**kwargs: Any) -> Rig:
        r = Rig(tmp_path / f"rig{len(made)}", **kwargs)
        made.append(r)
        return r

    yield make
    for r in made:
        if r.svc.state != "stopped":
            r.close()
