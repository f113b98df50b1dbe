"""Bad command-line arguments: ``error: ...`` (or typer's usage error) on stderr, exit 2, no traceback."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from services.cli.main import app

runner = CliRunner()


def _refused(args: list[str], *expected: str) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert not isinstance(result.exception, Exception) or isinstance(result.exception, SystemExit)
    # typer's error panel wraps long messages anywhere, so compare without spaces and borders.
    text = re.sub(r"[\s│]", "", result.stderr)
    for part in expected:
        assert re.sub(r"\s", "", part) in text, result.stderr
    return result.stderr


@pytest.mark.parametrize("args, problem", [
    (["--days", "-5"], "--days"),
    (["--days", "0"], "--days"),
    (["--names", "vision,"], "certificate name ''"),
    (["--names", "../evil"], "certificate name '../evil'"),
    (["--names", "ca"], "'ca' is the CA's"),
    (["--san", "edge.local,"], "empty host name"),
])
def test_certs_refuses_bad_arguments_and_writes_nothing(tmp_path: Path, args: list[str], problem: str) -> None:
    out = tmp_path / "certs"
    _refused(["certs", str(out), *args], problem)
    assert list(tmp_path.iterdir()) == []


def test_certs_with_good_arguments_still_writes_the_pairs(tmp_path: Path) -> None:
    result = runner.invoke(app, ["certs", str(tmp_path), "--names", "vision,tool-2", "--days", "1"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ca.key", "ca.pem", "tool-2.key", "tool-2.pem",
                                                          "vision.key", "vision.pem"]


@pytest.mark.parametrize("command", [["status"], ["echo", "vision/events", "--timeout", "1"]])
def test_an_invalid_robot_id_is_refused(command: list[str]) -> None:
    _refused([*command, "--robot", "A"], "--robot", "robot id 'A'")


def test_echo_refuses_an_invalid_key_expression() -> None:
    _refused(["echo", "brian//x", "--timeout", "1"], "error:", "brian//x")


@pytest.mark.parametrize("option", ["--count", "--timeout"])
def test_echo_refuses_a_negative_count_or_timeout(option: str) -> None:
    _refused(["echo", "vision/events", option, "-1"], option)


def test_fit_user_model_refuses_a_missing_log(tmp_path: Path) -> None:
    _refused(["train", "fit-user-model", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path / "um.yaml")],
             "missing.jsonl")
    assert not (tmp_path / "um.yaml").exists()


def test_fit_user_model_names_an_output_it_cannot_write(tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    log.write_text('{"robot": "help", "person": "ask_help"}\n')
    _refused(["train", "fit-user-model", str(log), "--out", str(tmp_path / "no" / "um.yaml")], "error:", "um.yaml")


@pytest.mark.parametrize("value", ["nan", "-0.1", "1.5"])
def test_speech_recognize_checks_reject_below_like_the_config(tmp_path: Path, value: str) -> None:
    _refused(["speech", "recognize", str(tmp_path / "a.wav"), "--reject-below", value],
             "error:", "--reject-below", "less than or equal to 1" if value != "-0.1" else "greater than")


@pytest.mark.parametrize("command", [["up"], ["doctor"]])
def test_a_deploy_section_of_the_wrong_shape_is_a_config_error(tmp_path: Path, command: list[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("deploy: [vision]\n")
    result = runner.invoke(app, [*command, "--config", str(bad)])
    assert result.exit_code == 2, (result.output, result.exception)
    assert "bad.yaml" in result.output and "deploy must be a mapping" in result.output


def test_speech_overrides_keep_the_profile_settings_and_apply_valid_values() -> None:
    from common.config import load_config
    from services.speech.cli import _settings
    from services.speech.config import SpeechConfig

    profile = load_config(SpeechConfig, "speech").speech
    assert _settings(None) == profile
    assert _settings(None, reject_below=0.5, confidence=None) == profile.model_copy(update={"reject_below": 0.5})
