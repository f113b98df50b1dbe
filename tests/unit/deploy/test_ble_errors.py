"""A Bluetooth stack that is not there is reported in words: D-Bus, BlueZ, the adapter.

On a host without D-Bus, bleak fails with a bare ``FileNotFoundError: [Errno 2] No such file or
directory`` (the system bus socket); the physio log must say what is missing instead.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import pytest
from bleak.exc import BleakBluetoothNotAvailableError, BleakBluetoothNotAvailableReason, BleakDBusError

from services.physio.config import BleSettings, PhysioSettings
from services.physio.sources.ble import BleSource, FoundDevice, explain_stack_error


def test_no_system_bus_names_d_bus_bluez_and_the_adapter(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DBUS_SYSTEM_BUS_ADDRESS", raising=False)
    text = explain_stack_error(FileNotFoundError(2, "No such file or directory"), "hci1")
    assert "D-Bus" in text and "BlueZ" in text and "hci1" in text
    assert "/run/dbus/system_bus_socket" in text
    assert "FileNotFoundError" in text  # the original error is kept, at the end


def test_bluez_not_running_is_said_so() -> None:
    exc = BleakDBusError("org.freedesktop.DBus.Error.ServiceUnknown", ["The name org.bluez was not provided"])
    text = explain_stack_error(exc, None)
    assert "BlueZ" in text and "not running" in text and "default Bluetooth adapter" in text


@pytest.mark.parametrize("msg, reason, words", [
    ("No Bluetooth adapters found.", BleakBluetoothNotAvailableReason.NO_BLUETOOTH, "no Bluetooth adapter"),
    ("No powered Bluetooth adapters found. Turn on Bluetooth and try again.",
     BleakBluetoothNotAvailableReason.POWERED_OFF, "powered off"),
    ("denied", BleakBluetoothNotAvailableReason.DENIED_BY_SYSTEM, "bluetooth group"),
])
def test_bluetooth_not_available_names_the_cause(msg: str, reason: Any, words: str) -> None:
    text = explain_stack_error(BleakBluetoothNotAvailableError(msg, reason), "hci0")
    assert words in text and "hci0" in text, text


def test_a_device_level_error_stays_as_it_was_with_the_adapter() -> None:
    text = explain_stack_error(TimeoutError("connect timed out"), None)
    assert text.startswith("TimeoutError: connect timed out")


class _Host:
    """The least of a SourceHost the ble source's error path needs."""

    def __init__(self) -> None:
        self.events: list[tuple[str, str, bool]] = []
        self.cond = threading.Condition()

    def call_soon_threadsafe(self, fn: Callable[[], None]) -> None:
        with self.cond:
            fn()
            self.cond.notify_all()

    def source_event(self, event: str, detail: str, *, warning: bool = False) -> None:
        self.events.append((event, detail, warning))

    def world_ns(self, wall_ns: int | None = None) -> int:
        return time.time_ns() if wall_ns is None else wall_ns


class _NoDbusApi:
    async def scan(self, timeout_s: float, adapter: str | None) -> list[FoundDevice]:
        raise FileNotFoundError(2, "No such file or directory")

    async def find(self, address: str, timeout_s: float, adapter: str | None) -> FoundDevice | None:
        raise FileNotFoundError(2, "No such file or directory")

    def client(self, device: FoundDevice, **kw: Any) -> Any:
        raise AssertionError("never reached")


def test_the_source_reports_the_explained_error() -> None:
    host = _Host()
    settings = PhysioSettings(source="ble", ble=BleSettings(adapter="hci0", reconnect_delay_s=0.01,
                                                            reconnect_max_delay_s=0.02))
    src = BleSource(host, settings, api=_NoDbusApi())  # type: ignore[arg-type]
    src.start()
    try:
        with host.cond:
            assert host.cond.wait_for(lambda: any(e[0] == "ble.error" for e in host.events), timeout=10)
        detail = next(d for e, d, _ in host.events if e == "ble.error")
        assert "D-Bus" in detail and "BlueZ" in detail and "hci0" in detail, detail
    finally:
        src.close()
    assert not src.running
