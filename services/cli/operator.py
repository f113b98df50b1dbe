"""``brian game ...`` and ``brian users ...``: what an operator asks deliberation.

- ``brian game start [--user ID]`` / ``stop`` / ``state``: the ``deliberation/game`` queryable.
- ``brian users list`` / ``export ID [--out FILE]`` / ``reset ID`` / ``delete ID --yes``: the
  ``deliberation/users`` queryable (people's learned state).

Both present the ``operator`` certificate in the router layout: the access control lets only the
operator ask these (``docs/architecture.md``, "Security of the router layout"). A refused or
unanswered query exits 1 with the reason; bad arguments exit 2.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, Iterator, Optional

import typer
from rich.console import Console

from common.config import ConfigError, ServiceConfig, load_config
from common.security import OPERATOR
from services.cli.options import ConfigOpt, ProfileOpt, RobotOpt, say_error, tool_bus

game_app = typer.Typer(add_completion=False, no_args_is_help=True,
                       help="Start, stop or inspect a robot's game (operator).")
users_app = typer.Typer(add_completion=False, no_args_is_help=True,
                        help="List, export, reset or delete people's learned state (operator).")
_out = Console()
_err = Console(stderr=True, soft_wrap=True)


TimeoutOpt = Annotated[float, typer.Option(min=0.1, max=60.0, help="Seconds to wait for deliberation")]


@contextmanager
def _deliberation(profile: str | None, config: Path | None, robot: str | None) -> Iterator[tuple[Any, str]]:
    """An operator session on the bus and the robot to ask; exits 2 on bad config, 1 if the bus fails."""
    try:
        cfg = load_config(ServiceConfig, OPERATOR, profile=profile, path=config)
    except ConfigError as exc:
        say_error(_err, str(exc))
        raise typer.Exit(2) from None
    with tool_bus(f"brian-{OPERATOR}", cfg.network.for_tool(OPERATOR), cfg.network.layout, _err) as bus:
        yield bus, robot or cfg.common.robot


def _ask(bus: Any, queryable: Any, robot: str, request: Any, timeout: float) -> Any:
    from common.bus import QueryError

    try:
        return bus.query(queryable, robot, request, timeout=timeout)
    except QueryError as exc:
        hint = " (is deliberation running for this robot, and is this host's certificate the operator's?)" \
            if exc.code in ("no_reply", "timeout") else ""
        say_error(_err, f"{robot}: {exc}{hint}")
        raise typer.Exit(1) from None


def _game(op: str, user: str | None, profile: str | None, config: Path | None, robot: str | None,
          timeout: float, as_json: bool) -> None:
    from common import topics
    from common.messages.deliberation import GameRequest

    with _deliberation(profile, config, robot) as (bus, rb):
        reply = _ask(bus, topics.DELIB_GAME_Q, rb, GameRequest(op=op, user_id=user), timeout)  # type: ignore[arg-type]
    if as_json:
        print(json.dumps(reply.model_dump(mode="json")))
    else:
        game = f" game {reply.game_id}" if reply.game_id else ""
        _out.print(f"{rb}:{game} {reply.message}")
    if not reply.ok:
        raise typer.Exit(1)


@game_app.command("start")
def game_start(
    user: Annotated[Optional[str], typer.Option(help="The person's id (default: the robot's guest, guest@ROBOT)")] = None,
    profile: ProfileOpt = None, config: ConfigOpt = None, robot: RobotOpt = None, timeout: TimeoutOpt = 5.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the reply as JSON")] = False,
) -> None:
    """Start a game with a person on a robot (the robot greets them)."""
    _game("start", user, profile, config, robot, timeout, as_json)


@game_app.command("stop")
def game_stop(profile: ProfileOpt = None, config: ConfigOpt = None, robot: RobotOpt = None,
              timeout: TimeoutOpt = 5.0,
              as_json: Annotated[bool, typer.Option("--json", help="Print the reply as JSON")] = False) -> None:
    """Stop the robot's game (what was learned is kept)."""
    _game("stop", None, profile, config, robot, timeout, as_json)


@game_app.command("state")
def game_state(profile: ProfileOpt = None, config: ConfigOpt = None, robot: RobotOpt = None,
               timeout: TimeoutOpt = 5.0,
               as_json: Annotated[bool, typer.Option("--json", help="Print the reply as JSON")] = False) -> None:
    """Whether the robot is playing, and the game's phase."""
    _game("state", None, profile, config, robot, timeout, as_json)


def _users(op: str, user: str | None, profile: str | None, config: Path | None, robot: str | None,
           timeout: float) -> Any:
    from common import topics
    from common.messages.deliberation import UsersRequest

    with _deliberation(profile, config, robot) as (bus, rb):
        reply = _ask(bus, topics.DELIB_USERS_Q, rb, UsersRequest(op=op, user_id=user), timeout)  # type: ignore[arg-type]
    if not reply.ok:
        say_error(_err, reply.message)
        raise typer.Exit(1)
    return reply


UserArg = Annotated[str, typer.Argument(help="The person's id")]


@users_app.command("list")
def users_list(profile: ProfileOpt = None, config: ConfigOpt = None, robot: RobotOpt = None,
               timeout: TimeoutOpt = 5.0,
               as_json: Annotated[bool, typer.Option("--json", help="Print JSON")] = False) -> None:
    """Every person deliberation keeps learned state for."""
    users = _users("list", None, profile, config, robot, timeout).users or []
    if as_json:
        print(json.dumps(users))
        return
    for u in users:
        _out.print(f"{u['user_id']}\tseq {u['seq']}" + (f"\tplaying on {', '.join(u['games'])}" if u.get("games") else ""))
    if not users:
        _out.print("nobody is stored")


@users_app.command("export")
def users_export(user: UserArg, profile: ProfileOpt = None, config: ConfigOpt = None, robot: RobotOpt = None,
                 timeout: TimeoutOpt = 5.0,
                 out: Annotated[Optional[Path], typer.Option(help="Write the JSON here (default: stdout)")] = None) -> None:
    """Everything stored about a person, as JSON."""
    text = json.dumps(_users("export", user, profile, config, robot, timeout).export, indent=1)
    if out is None:
        print(text)
        return
    try:
        out.write_text(text + "\n")
    except OSError as exc:
        say_error(_err, f"cannot write {out}: {exc.strerror}")
        raise typer.Exit(1) from None
    _out.print(f"wrote {out}")


@users_app.command("reset")
def users_reset(user: UserArg, profile: ProfileOpt = None, config: ConfigOpt = None, robot: RobotOpt = None,
                timeout: TimeoutOpt = 5.0) -> None:
    """Forget a person's learned values (they start again from stage 1); they stay listed."""
    _out.print(_users("reset", user, profile, config, robot, timeout).message)


@users_app.command("delete")
def users_delete(user: UserArg, profile: ProfileOpt = None, config: ConfigOpt = None, robot: RobotOpt = None,
                 timeout: TimeoutOpt = 5.0,
                 yes: Annotated[bool, typer.Option("--yes", help="Do it: there is no undo")] = False) -> None:
    """Forget a person entirely (values, counters, games). Needs --yes."""
    if not yes:
        say_error(_err, f"deleting {user} cannot be undone: add --yes (or export them first)")
        raise typer.Exit(2)
    _out.print(_users("delete", user, profile, config, robot, timeout).message)
