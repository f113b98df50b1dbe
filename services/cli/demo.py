"""``brian demo``: the whole system plays one game with a simulated person, and shows it."""

from __future__ import annotations

import logging
import os
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path
from unittest import mock

from rich.console import Console

from common import topics
from common.bus import Inbox, QueryError, ZenohBus
from common.config import ServiceConfig, load_config
from common.game import cell_name
from common.messages.base import DecodeError, decode
from common.messages.deliberation import GameRequest
from common.topics import SERVICES, liveliness_pattern, parse_liveliness_key
from services.cli.ports import free_base_port
from services.cli.supervisor import Supervisor

log = logging.getLogger(__name__)

_SHOWN = (
    topics.SIM_ACTS,
    topics.SIM_BOARD,
    topics.SPEECH_UTTERANCES,
    topics.DELIB_DECISION,
    topics.DELIB_USER_STATE,
    topics.DELIB_GAME,
    topics.ACTUATION_ACTIONS,
    topics.PHYSIO_SENSOR,
)
_EMOTION_STYLE = {"happy": "green", "neutral": "white", "sad": "blue"}


def wait_alive(bus: ZenohBus, robot: str, services: list[str], timeout: float) -> set[str]:
    """Wait until every service's liveliness token is seen (or ``timeout``); return those alive."""
    deadline = time.monotonic() + timeout
    alive: set[str] = set()
    while time.monotonic() < deadline:
        alive = {p[1] for k in bus.alive(liveliness_pattern(robot), timeout=0.5) if (p := parse_liveliness_key(k))}
        if set(services) <= alive:
            break
        time.sleep(0.1)  # polling a remote state with a bounded deadline, not synchronising a test
    return alive


class Transcript:
    """Prints what the robot and the person do, with user state and robot emotion."""

    def __init__(self, console: Console, time_scale: float) -> None:
        """Args:
        console: Where to print.
        time_scale: To show world time.
        """
        self.c = console
        self.scale = time_scale
        self.t0 = time.monotonic()
        self.board = None
        self.user_state = "neutral"
        self.ended = None
        self.lines = 0

    def _t(self) -> str:
        return f"{(time.monotonic() - self.t0) * self.scale:7.1f}s"

    def show(self, key: str, msg: object) -> None:
        """Print one message as a transcript line."""
        kind = getattr(msg, "KIND", "")
        self.lines += 1
        if kind == "sim.board":
            self.board = msg
        elif kind == "sim.person_act":
            if msg.act == "move":  # type: ignore[attr-defined]
                self.c.print(f"{self._t()}  [cyan]person[/cyan]  {self._move(msg.move)}")  # type: ignore[attr-defined]
            else:
                self.c.print(f'{self._t()}  [cyan]person[/cyan]  says "{msg.text}"')  # type: ignore[attr-defined]
        elif kind == "speech.utterance":
            if msg.rejected:  # type: ignore[attr-defined]
                self.c.print(f"{'':9}  [dim]speech  rejected: {msg.reject_reason}[/dim]")  # type: ignore[attr-defined]
            else:
                h = msg.hypotheses[0]  # type: ignore[attr-defined]
                slots = ", ".join(f"{k}={v}" for k, v in h.slots.items())
                self.c.print(f"{'':9}  [dim]speech  heard {h.intent}({slots}) confidence {h.confidence:.2f}[/dim]")
        elif kind == "deliberation.user_state":
            self.user_state = msg.state  # type: ignore[attr-defined]
        elif kind == "deliberation.decision":
            d = msg
            extra = " [yellow]explored[/yellow]" if d.explored else ""  # type: ignore[attr-defined]
            if d.reward is not None:  # type: ignore[attr-defined]
                extra += f" reward {d.reward:+.1f}"  # type: ignore[attr-defined]
            self.c.print(
                f"{'':9}  [dim]#{d.interaction} {d.trigger}: user {d.user_state}, robot {d.emotion}, "  # type: ignore[attr-defined]
                f"{d.policy} -> {d.behaviour}{extra}[/dim]"  # type: ignore[attr-defined]
            )
        elif kind == "actuation.action" and msg.status == "started":  # type: ignore[attr-defined]
            style = _EMOTION_STYLE.get(msg.emotion, "white")  # type: ignore[attr-defined]
            self.c.print(
                f"{self._t()}  [bold {style}]robot[/bold {style}]   ({msg.emotion}, {msg.gesture}) "  # type: ignore[attr-defined]
                f"{msg.utterance}"  # type: ignore[attr-defined]
            )
        elif kind == "actuation.action" and msg.status == "interrupted":  # type: ignore[attr-defined]
            why = msg.error or "interrupted"  # type: ignore[attr-defined]
            why = why if why.startswith("cut short") else f"cut short: {why}"
            self.c.print(f"{self._t()}  [dim]robot   ({why})[/dim]")
        elif kind == "physio.sensor_state":
            self.c.print(f"{'':9}  [dim]physio  {msg.state} {msg.detail}[/dim]")  # type: ignore[attr-defined]
        elif kind == "deliberation.game":
            if msg.event == "ended":  # type: ignore[attr-defined]
                self.ended = msg
            self.c.print(f"{self._t()}  [bold]game {msg.event}[/bold] {msg.reason}")  # type: ignore[attr-defined]

    def _move(self, move: dict) -> str:
        names = self.board.face_names if self.board else None
        faces = self.board.faces if self.board else None

        def face(c: int) -> str:
            return names[faces[c]] if names and faces else "?"

        if move["kind"] == "flip_up":
            return f"turns over {cell_name(move['cell'])}: {face(move['cell'])}"
        cells = " and ".join(cell_name(c) for c in move["cells"])
        return ("turns back " if move["kind"] == "flip_back" else "removes the pair ") + cells


def prepare_stage1(profile: str | None, env: dict[str, str], console: Console) -> None:
    """Train and cache the stage-1 policy here, with a message, if deliberation would have to at start.

    Deliberation trains it on first use (about a minute for the shipped settings); done here, the
    person sees why the first run waits, and the service comes up at once with the cached file.
    """
    from services.deliberation.config import DeliberationConfig
    from services.deliberation.learned import ensure_stage1, stage1_cache_path
    from services.deliberation.training import REFRESH_EPISODES

    with mock.patch.dict(os.environ, env):
        cfg = load_config(DeliberationConfig, "deliberation", profile=profile)
    if cfg.deliberation.policy != "maxq":
        return
    learned, data_dir, seed = cfg.deliberation.learned, cfg.common.data_dir, cfg.common.seed
    path = learned.stage1_file or stage1_cache_path(learned, data_dir, seed)
    if path.exists():
        return
    t0 = time.monotonic()
    with console.status(f"training the stage-1 policy on the simulated person (first run: {learned.stage1_episodes} "
                        f"games{' and a refresh' if REFRESH_EPISODES else ''}, seed {seed}) ..."):
        ensure_stage1(learned, data_dir, seed)
    console.print(f"stage-1 policy trained in {time.monotonic() - t0:.0f} s, cached in {path}")


DEMO_GAME_WORLD_S = 1000.0
"""World seconds the demo allows a game by default (simulated games take 130-260)."""


def _exit_on(signum: int, _frame: object) -> None:
    # SIGTERM or SIGHUP (a closed terminal) end the demo as Ctrl-C does: through its finally,
    # which stops the services (they run in sessions of their own, so no signal reaches them).
    raise SystemExit(128 + signum)


def run_demo(profile: str | None, time_scale: float, seed: int, person: str, timeout: float,
             log_dir: Path | None, console: Console) -> int:
    """Run the demo; 0 when a whole game was played and everything stopped cleanly."""
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, _exit_on)
    base = load_config(ServiceConfig, "tool", profile=profile)
    port = free_base_port(base.network.host)
    env = {
        "BRIAN_COMMON__TIME_SCALE": str(time_scale),
        "BRIAN_COMMON__SEED": str(seed),
        "BRIAN_NETWORK__BASE_PORT": str(port),
        "BRIAN_SIM__PROFILE": person,
        "BRIAN_ACTUATION__PRINT_TRANSCRIPT": "false",
    }
    if profile:
        env["BRIAN_PROFILE"] = profile
    logs = log_dir or Path(tempfile.mkdtemp(prefix="brian-demo-"))
    # The demo's simulated person gets a store of their own, not the robot's real one, and a new
    # one every run: a game left in it by an interrupted demo (or what the last one learned)
    # would otherwise be resumed, or played against, by the next demo in the same log folder.
    store_dir = Path(tempfile.mkdtemp(prefix="brian-demo-store-"))
    env["BRIAN_DELIBERATION__STORE_FILE"] = str(store_dir / "users.sqlite3")
    robot = base.common.robot
    net = base.network.model_copy(update={"base_port": port})
    sup = Supervisor(list(SERVICES), env=env, log_dir=logs, restart=False)
    console.print(f"[bold]Brian demo[/bold]: six processes on loopback ports {port}-{port + len(SERVICES) - 1}, "
                  f"time x{time_scale:g}, person '{person}', seed {seed}; logs in {logs}")
    prepare_stage1(profile, env, console)
    started = time.monotonic()
    sup.start()
    code = 1
    try:
        with ZenohBus("brian-demo", net.for_tool()) as bus:
            alive = wait_alive(bus, robot, list(SERVICES), timeout=30.0)
            if set(SERVICES) - alive:
                console.print(f"[red]services did not come up: {sorted(set(SERVICES) - alive)}[/red]")
                return 1
            console.print(f"all services alive after {time.monotonic() - started:.1f} s\n")
            inbox = Inbox()
            for t in _SHOWN:
                bus.subscribe(t, robot, inbox)
            tr = Transcript(console, time_scale)
            try:
                reply = bus.query(topics.DELIB_GAME_Q, robot, GameRequest(op="start", user_id=f"demo-{person}"))
            except QueryError as exc:
                console.print(f"[red]could not start a game: {exc}[/red]")
                return 1
            deadline = started + timeout
            while tr.ended is None and time.monotonic() < deadline:
                dead = sorted(n for n, c in sup.children.items() if c.proc is None)
                if dead:
                    console.print(f"[red]{', '.join(dead)} exited during the game (see {logs})[/red]")
                    break
                item = inbox.get(timeout=0.5)
                if item is None:
                    continue
                try:
                    _, msg = decode(item.payload)
                except DecodeError as exc:
                    console.print(f"[red]undecodable message on {item.key}: {exc}[/red]")
                    continue
                tr.show(item.key, msg)
            if tr.ended is None:
                if time.monotonic() >= deadline:
                    console.print(f"[red]the game did not finish within {timeout:.0f} s[/red]")
                try:
                    bus.query(topics.DELIB_GAME_Q, robot, GameRequest(op="stop"))
                except QueryError as exc:
                    console.print(f"[red]could not stop the game: {exc}[/red]")
            else:
                stats = tr.ended.stats
                console.print(f"\n[bold]game over[/bold] ({tr.ended.reason}): {stats}; game {reply.game_id}")
                code = 0 if tr.ended.reason == "all pairs found" else 1
    finally:
        codes = sup.stop()
        shutil.rmtree(store_dir, ignore_errors=True)
        bad = {n: c for n, c in codes.items() if c != 0}
        console.print(f"stopped all services in {time.monotonic() - started:.1f} s total"
                      + (f"; [red]unclean exits {bad}[/red]" if bad else ", all exited cleanly"))
        if bad:
            code = 1
    return code
