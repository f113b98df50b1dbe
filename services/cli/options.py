"""Options shared by the ``brian`` commands (profile, config file, robot id)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer
from rich.console import Console
from rich.markup import escape

from common.topics import check_robot

if TYPE_CHECKING:
    from common.bus import ZenohBus
    from common.config import ZenohSettings


def say_error(console: Console, text: str) -> None:
    """Print ``error: text`` in red, ``text`` as it is (rich would take ``[...]`` in it for markup)."""
    console.print(f"[red]error:[/red] {escape(text)}")


@contextmanager
def tool_bus(name: str, zenoh_settings: ZenohSettings, layout: str, console: Console) -> Iterator[ZenohBus]:
    """A tool's session on the bus; a session that cannot open (no router within its timeout, a
    certificate it cannot read) is one line on ``console`` and exit 1, not a traceback."""
    import zenoh

    from common.bus import ZenohBus
    from common.config import ConfigError

    try:
        bus = ZenohBus(name, zenoh_settings).open()
    except ConfigError as exc:
        say_error(console, str(exc))
        raise typer.Exit(2) from None
    except zenoh.ZError as exc:
        say_error(console, f"cannot open a session on the bus ({layout} layout): {str(exc).split(' at /')[0]}")
        raise typer.Exit(1) from None
    try:
        yield bus
    finally:
        bus.close()


def robot_id(value: str | None) -> str | None:
    """Typer callback: a ``--robot`` that is not a valid robot id is a usage error."""
    if value is None:
        return None
    try:
        return check_robot(value)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None


ProfileOpt = Annotated[Optional[str], typer.Option("--profile", "-p", help="deploy/<profile>.yaml (default: local)")]
ConfigOpt = Annotated[Optional[Path], typer.Option("--config", "-c", help="A config file instead of a profile")]
RobotOpt = Annotated[Optional[str], typer.Option(help="Robot id (default: the profile's)", callback=robot_id)]
