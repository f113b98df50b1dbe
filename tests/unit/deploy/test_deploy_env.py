"""``BRIAN_DEPLOY__SERVICES`` overrides a profile's ``deploy.services``, like every other value."""

from __future__ import annotations

import pytest

from common.config import ConfigError, deploy_settings


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("BRIAN_DEPLOY__SERVICES", "BRIAN_CONFIG", "BRIAN_PROFILE"):
        monkeypatch.delenv(name, raising=False)


def test_without_the_variable_the_profile_decides() -> None:
    assert deploy_settings("robot").services == ["vision", "speech", "physio", "actuation"]
    assert deploy_settings("local").services == []


def test_the_variable_overrides_the_profile(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BRIAN_DEPLOY__SERVICES", '["vision", "sim"]')
    assert deploy_settings("robot").services == ["vision", "sim"]
    assert deploy_settings("local").services == ["vision", "sim"]


def test_an_empty_list_means_every_service(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BRIAN_DEPLOY__SERVICES", "[]")
    assert deploy_settings("robot").services == []


def test_brian_up_and_doctor_take_the_override(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.cli.main import _profile_services

    monkeypatch.setenv("BRIAN_DEPLOY__SERVICES", '["physio"]')
    assert _profile_services("robot", None) == ["physio"]


@pytest.mark.parametrize("value, problem", [
    ("vision,sim", "BRIAN_DEPLOY__SERVICES"),
    ('"vision"', "BRIAN_DEPLOY__SERVICES"),
    ('["vison"]', "unknown service 'vison'"),
])
def test_a_bad_value_is_a_config_error_that_names_the_variable(monkeypatch: pytest.MonkeyPatch, value: str,
                                                                problem: str) -> None:
    monkeypatch.setenv("BRIAN_DEPLOY__SERVICES", value)
    with pytest.raises(ConfigError, match=problem) as info:
        deploy_settings("robot")
    assert "BRIAN_DEPLOY__SERVICES" in str(info.value)
