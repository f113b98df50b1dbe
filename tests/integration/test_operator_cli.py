"""``brian game`` and ``brian users`` against a real deliberation process on loopback."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from services.cli.main import app


def brian(system, *args: str):
    env = {**system.env, "BRIAN_COMMON__LOG_LEVEL": "WARNING"}
    return CliRunner().invoke(app, list(args), env=env)


def test_an_operator_starts_inspects_and_stops_a_game_and_manages_the_persons_data(system_factory) -> None:
    system = system_factory(services=["deliberation"]).start()
    state = brian(system, "game", "state", "--json")
    assert state.exit_code == 0, state.output
    assert json.loads(state.output)["active"] is False

    started = brian(system, "game", "start", "--user", "ana")
    assert started.exit_code == 0 and "started" in started.output, started.output
    again = brian(system, "game", "start", "--user", "bo")
    assert again.exit_code == 1 and "busy" in again.output  # one game per robot

    listed = brian(system, "users", "list", "--json")
    assert listed.exit_code == 0 and "ana" in {u["user_id"] for u in json.loads(listed.output)}
    refused = brian(system, "users", "reset", "ana")
    assert refused.exit_code == 1 and "stop the game first" in refused.output

    stopped = brian(system, "game", "stop")
    assert stopped.exit_code == 0 and "stopped" in stopped.output, stopped.output
    exported = brian(system, "users", "export", "ana")
    assert exported.exit_code == 0 and json.loads(exported.output)["user_id"] == "ana"
    assert brian(system, "users", "delete", "ana").exit_code == 2  # not without --yes
    deleted = brian(system, "users", "delete", "ana", "--yes")
    assert deleted.exit_code == 0, deleted.output
    gone = brian(system, "users", "export", "ana")
    assert gone.exit_code == 1 and "no learned state" in gone.output


def test_with_no_deliberation_the_operator_is_told_so(system_factory) -> None:
    system = system_factory(services=[])
    result = brian(system, "game", "state", "--timeout", "1")
    assert result.exit_code == 1 and "nothing serves" in result.output
