"""The Service lifecycle without a network: what stop() runs after a start that failed part-way."""

from __future__ import annotations

import logging

import pytest

import common.service as service_module
from common.config import ConfigError, ServiceConfig, ZenohSettings
from common.service import Service


class _Probe(Service):
    """Records which hooks ran; ``fail_configure`` makes configure raise before building anything."""

    name = "lifecycle-probe"

    def __init__(self, config: ServiceConfig, fail_configure: bool) -> None:
        super().__init__(config)
        self.fail_configure = fail_configure
        self.calls: list[str] = []

    def configure(self) -> None:
        self.calls.append("configure")
        if self.fail_configure:
            raise ConfigError("lifecycle-probe.widget: no such widget")
        self.widget = object()

    def on_stop(self) -> None:
        self.calls.append("on_stop")
        assert self.widget is not None


class _NoBus:
    def __init__(self, name: str, settings: object) -> None:
        pass

    def open(self) -> _NoBus:
        raise OSError("no network in this test")


def test_a_service_whose_configure_fails_stops_without_running_on_stop(caplog) -> None:
    svc = _Probe(ServiceConfig(), fail_configure=True)
    with caplog.at_level(logging.INFO), pytest.raises(ConfigError, match="no such widget"):
        svc.run(install_signals=False)
    assert svc.calls == ["configure"]
    assert svc.state == "stopped"
    assert svc.counters["handler_errors"] == 0
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR]


def test_a_configured_service_whose_bus_fails_still_releases_what_configure_built(monkeypatch) -> None:
    monkeypatch.setattr(service_module, "ZenohBus", _NoBus)
    svc = _Probe(ServiceConfig(zenoh=ZenohSettings()), fail_configure=False)
    with pytest.raises(OSError, match="no network"):
        svc.run(install_signals=False)
    assert svc.calls == ["configure", "on_stop"]
    assert svc.state == "stopped" and svc.counters["handler_errors"] == 0
