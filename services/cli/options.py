"""Options shared by the ``brian`` commands (profile, config file, robot id)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from common.topics import check_robot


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
