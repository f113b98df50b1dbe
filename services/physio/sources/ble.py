"""The ``ble`` source: any Bluetooth LE heart-rate monitor with the standard Heart Rate Profile.

Chest straps (Polar H9/H10, Garmin HRM, Wahoo TICKR), many watches in broadcast mode and
pulse oximeters expose the Heart Rate service (0x180D) with the Heart Rate Measurement
characteristic (0x2A37), which notifies about once a second. This source:

1. finds the monitor: by ``ble.address``, or by scanning for devices that advertise 0x180D
   (optionally only names containing ``ble.name``) and taking the strongest signal, once: after
   a drop it looks for that strap's address again, not for the strongest signal (which may be
   someone else's);
2. connects and subscribes to 0x2A37;
3. hands every notification, stamped with its arrival time, to the service loop, where it is
   parsed by :mod:`services.physio.hrp` (a malformed packet is counted as ``ble.malformed``
   and dropped) and fed to the pipeline with its sensor-contact flag;
4. after a drop, a failed attempt, or a link that stays silent for ``ble.stall_timeout_s``,
   tries again after ``ble.reconnect_delay_s``, doubling up to ``ble.reconnect_max_delay_s``.

bleak is asyncio-based; its loop runs in a thread of its own (``physio-ble``), never on the
service loop. The BLE stack sits behind :class:`BleApi`, so tests inject a fake one
(:mod:`services.physio.sources.fake_ble`) and another stack could be plugged in by config.
"""

from __future__ import annotations

import asyncio
import importlib
import os
import sys
import threading
import time
from collections.abc import Callable, Coroutine
from contextlib import suppress
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from common.config import ConfigError
from services.physio.hrp import (
    HEART_RATE_MEASUREMENT_UUID,
    HEART_RATE_SERVICE_UUID,
    HeartRateMeasurement,
    HrpParseError,
    parse_heart_rate_measurement,
)
from services.physio.sources.base import HeartRateSource, SourceHost

if TYPE_CHECKING:
    from services.physio.config import BleSettings, PhysioSettings

__all__ = ["BleApi", "BleClient", "BleSource", "BleakApi", "FoundDevice", "explain_stack_error", "load_api", "scan"]

T = TypeVar("T")
_DISCONNECT_TIMEOUT_S = 5.0
_JOIN_TIMEOUT_S = 5.0

NotifyCallback = Callable[[Any, bytearray], None]
"""bleak's notification callback: (characteristic, value)."""


@dataclass(frozen=True)
class FoundDevice:
    """A heart-rate monitor seen by a scan.

    Attributes:
        address: Its address (a MAC, or a UUID on macOS).
        name: Its advertised name, if any.
        rssi: Signal strength in dBm, if known (higher is closer).
        handle: The BLE stack's own handle (a bleak ``BLEDevice``), given back to
            :meth:`BleApi.client`.
    """

    address: str
    name: str | None
    rssi: int | None
    handle: Any = None

    def describe(self) -> str:
        """``"Polar H10 1234 (A0:9E:1A:12:34:56)"``."""
        return f"{self.name or 'unnamed'} ({self.address})"


class BleClient(Protocol):
    """The part of ``bleak.BleakClient`` this source uses."""

    async def connect(self) -> None:
        """Connect (raises on failure or time-out)."""

    async def start_notify(self, char_specifier: str, callback: NotifyCallback) -> None:
        """Subscribe to a characteristic's notifications."""

    async def disconnect(self) -> None:
        """Disconnect (harmless if already disconnected)."""


class BleApi(Protocol):
    """A BLE stack: find heart-rate monitors and make clients for them."""

    async def scan(self, timeout_s: float, adapter: str | None) -> list[FoundDevice]:
        """Every device advertising the Heart Rate service seen within ``timeout_s``."""

    async def find(self, address: str, timeout_s: float, adapter: str | None) -> FoundDevice | None:
        """The device with ``address``, or None if it is not seen within ``timeout_s``."""

    def client(
        self,
        device: FoundDevice,
        *,
        disconnected_callback: Callable[[], None],
        timeout_s: float,
        adapter: str | None,
    ) -> BleClient:
        """A client for ``device``; ``disconnected_callback`` runs (on the BLE loop) on a drop."""


class BleakApi:
    """:class:`BleApi` on bleak (BlueZ on Linux, CoreBluetooth on macOS, WinRT on Windows).

    Raises:
        ConfigError: If bleak is not installed.
    """

    def __init__(self) -> None:
        try:
            import bleak
        except ImportError as exc:
            raise ConfigError(f"the ble heart-rate source needs the 'bleak' package ({exc})") from None
        self._bleak = bleak

    @staticmethod
    def _stack_args(adapter: str | None) -> dict[str, Any]:
        return {"bluez": {"adapter": adapter}} if adapter else {}

    async def scan(self, timeout_s: float, adapter: str | None) -> list[FoundDevice]:
        """See :meth:`BleApi.scan`; sorted by signal strength, strongest first."""
        found = await self._bleak.BleakScanner.discover(
            timeout=timeout_s,
            return_adv=True,
            service_uuids=[HEART_RATE_SERVICE_UUID],
            **self._stack_args(adapter),
        )
        out = []
        for device, adv in found.values():
            # The service filter is only a hint to some platforms; check the advertisement.
            if HEART_RATE_SERVICE_UUID not in {u.lower() for u in adv.service_uuids}:
                continue
            out.append(FoundDevice(device.address, adv.local_name or device.name, adv.rssi, device))
        return sorted(out, key=lambda d: -(d.rssi if d.rssi is not None else -1000))

    async def find(self, address: str, timeout_s: float, adapter: str | None) -> FoundDevice | None:
        """See :meth:`BleApi.find`."""
        device = await self._bleak.BleakScanner.find_device_by_address(
            address, timeout=timeout_s, **self._stack_args(adapter)
        )
        return None if device is None else FoundDevice(device.address, device.name, None, device)

    def client(
        self,
        device: FoundDevice,
        *,
        disconnected_callback: Callable[[], None],
        timeout_s: float,
        adapter: str | None,
    ) -> BleClient:
        """See :meth:`BleApi.client`."""
        return self._bleak.BleakClient(
            device.handle if device.handle is not None else device.address,
            disconnected_callback=lambda _client: disconnected_callback(),
            timeout=timeout_s,
            **self._stack_args(adapter),
        )


def load_api(name: str, options: dict[str, Any]) -> BleApi:
    """The BLE stack named in config: ``"bleak"``, ``"fake"`` or ``"package.module:factory"``.

    Raises:
        ConfigError: For a name that cannot be imported or options the factory rejects.
    """
    if name == "bleak":
        target = "services.physio.sources.ble:BleakApi"
    elif name == "fake":
        target = "services.physio.sources.fake_ble:FakeBleApi"
    elif ":" in name:
        target = name
    else:
        raise ConfigError(f"unknown BLE api {name!r}; valid: bleak, fake, or 'package.module:factory'")
    module_name, _, attr = target.partition(":")
    try:
        factory = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"BLE api {name!r} cannot be loaded: {exc}") from None
    try:
        return factory(**options)
    except TypeError as exc:
        raise ConfigError(f"BLE api {name!r} rejects its api_options {sorted(options)}: {exc}") from None


def scan(api: BleApi, timeout_s: float, adapter: str | None = None) -> list[FoundDevice]:
    """Scan for heart-rate monitors from synchronous code (``brian physio scan``)."""
    return asyncio.run(api.scan(timeout_s, adapter))


_DEFAULT_SYSTEM_BUS = "unix:path=/run/dbus/system_bus_socket"


def explain_stack_error(exc: BaseException, adapter: str | None) -> str:
    """What a failure of the BLE stack means, in words, followed by the original error.

    On Linux bleak talks to BlueZ (``bluetoothd``) over the system D-Bus: no D-Bus socket shows
    up as a bare ``FileNotFoundError``, no BlueZ as a D-Bus ``ServiceUnknown``, an adapter that
    is missing or off as ``BleakBluetoothNotAvailableError``. Other errors (a device that does
    not answer) are given as they are, with the adapter.
    """
    where = f"adapter {adapter}" if adapter else "the default Bluetooth adapter"
    raw = f"{type(exc).__name__}: {exc}"
    dbus_error = str(getattr(exc, "dbus_error", "") or "")
    reason = getattr(getattr(exc, "reason", None), "name", "") if type(exc).__name__ == \
        "BleakBluetoothNotAvailableError" else ""
    if dbus_error == "org.freedesktop.DBus.Error.ServiceUnknown":
        return (f"BlueZ (bluetoothd) is not running, so {where} cannot be used: start it "
                f"(systemctl start bluetooth) [{raw}]")
    if dbus_error == "org.bluez.Error.NotReady" or reason == "POWERED_OFF":
        return f"{where} is powered off: is Bluetooth on? (rfkill unblock bluetooth; bluetoothctl power on) [{raw}]"
    if "AccessDenied" in dbus_error or reason.startswith("DENIED"):
        return (f"this user may not use BlueZ over D-Bus ({where}): add it to the bluetooth group "
                f"(usermod -aG bluetooth USER) [{raw}]")
    if reason in ("NO_BLUETOOTH", "NO_BLE_CENTRAL_ROLE") or (adapter and dbus_error.endswith("UnknownObject")):
        return (f"no Bluetooth adapter ({where}, BLE central role) found by BlueZ: is Bluetooth on, is the "
                f"adapter plugged in and its name right (bluetoothctl list)? [{raw}]")
    if (isinstance(exc, (FileNotFoundError, ConnectionRefusedError, PermissionError)) and exc.filename is None
            and sys.platform.startswith("linux")):
        bus = os.environ.get("DBUS_SYSTEM_BUS_ADDRESS") or _DEFAULT_SYSTEM_BUS
        return (f"cannot reach the system D-Bus at {bus.removeprefix('unix:path=')}, through which BlueZ "
                f"drives {where}: is Bluetooth on, and are D-Bus and BlueZ (bluetoothd) running? [{raw}]")
    return f"{raw} ({where})"


class _Stopped(Exception):
    """The source is closing: unwind whatever the BLE loop is doing."""


class BleSource(HeartRateSource):
    """Heart rate from a Bluetooth LE Heart Rate Profile monitor, kept connected.

    Events reported to the host (counted as ``source.<event>`` in status): ``ble.scanning``,
    ``ble.not_found``, ``ble.connecting``, ``ble.connected``, ``ble.dropped``, ``ble.stalled``,
    ``ble.error``. Rejected input: ``ble.malformed`` (a packet that does not match its own
    flags).

    Args:
        host: The physio service.
        settings: The physio section of the config (``settings.ble`` is used).
        api: The BLE stack; default: the one named by ``settings.ble.api``.
    """

    name = "ble"

    def __init__(self, host: SourceHost, settings: PhysioSettings, *, api: BleApi | None = None) -> None:
        super().__init__(host, settings)
        self._cfg: BleSettings = settings.ble
        self._api = api if api is not None else load_api(self._cfg.api, self._cfg.api_options)
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop_evt: asyncio.Event | None = None
        self._wake: asyncio.Event | None = None
        self._last_packet = 0.0
        self._session_packets = 0
        self._state = "not started"
        self._rr_intervals = 0
        self._pinned: str | None = None  # the strap a scan found (BLE thread)
        self.last_measurement: HeartRateMeasurement | None = None
        """The latest parsed notification (loop thread), with energy and RR-intervals."""

    # -- lifecycle (service loop) ----------------------------------------------------------------
    def start(self) -> None:
        """Start the BLE thread: find, connect, subscribe, and keep doing so."""
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._thread_main, name="physio-ble", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Disconnect and end the BLE thread (waits a few seconds at most)."""
        self._stopping.set()
        loop, stop_evt = self._loop, self._stop_evt
        if loop is not None and stop_evt is not None:
            with suppress(RuntimeError):  # the loop may have just finished
                loop.call_soon_threadsafe(stop_evt.set)
        if self._thread is not None:
            self._thread.join(_JOIN_TIMEOUT_S)

    @property
    def running(self) -> bool:
        """Whether the BLE thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def notes(self) -> list[str]:
        """The link's state and what has come over it."""
        return [f"ble: {self._state}; {self._rr_intervals} RR-intervals received"]

    # -- hand-over to the service loop -----------------------------------------------------------
    def _report(self, event: str, detail: str, *, warning: bool = False, state: str | None = None) -> None:
        def on_loop() -> None:
            if state is not None:
                self._state = state
            self.host.source_event(event, detail, warning=warning)

        self.host.call_soon_threadsafe(on_loop)

    def _on_notify(self, _characteristic: Any, data: bytearray) -> None:
        wall_ns = time.time_ns()
        payload = bytes(data)
        self._last_packet = time.monotonic()
        self._session_packets += 1
        self.host.call_soon_threadsafe(lambda: self._deliver(wall_ns, payload))

    def _deliver(self, wall_ns: int, payload: bytes) -> None:
        try:
            m = parse_heart_rate_measurement(payload)
        except HrpParseError as exc:
            self.host.source_error("ble.malformed", str(exc))
            return
        self.last_measurement = m
        self._rr_intervals += len(m.rr_intervals_s)
        self.host.feed(self.arrival_time(wall_ns), m.bpm, m.contact)

    # -- the BLE thread --------------------------------------------------------------------------
    def _thread_main(self) -> None:
        try:
            asyncio.run(self._main())
        except Exception as exc:  # noqa: BLE001 - the service must hear why its sensor is gone
            self._report("ble.error", f"BLE thread ended: {type(exc).__name__}: {exc}", warning=True,
                         state="BLE thread ended")

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop_evt = asyncio.Event()
        self._wake = asyncio.Event()
        if self._stopping.is_set():
            return
        delay = self._cfg.reconnect_delay_s
        try:
            while not self._stopping.is_set():
                flowed = await self._session()
                if flowed:
                    delay = self._cfg.reconnect_delay_s
                await self._until_stopped(asyncio.sleep(delay))
                if not flowed:
                    delay = min(delay * 2, self._cfg.reconnect_max_delay_s)
        except _Stopped:
            pass
        self._report("ble.stopped", "", state="stopped")

    async def _until_stopped(self, coro: Coroutine[Any, Any, T]) -> T:
        assert self._stop_evt is not None
        task = asyncio.ensure_future(coro)
        stop = asyncio.ensure_future(self._stop_evt.wait())
        await asyncio.wait({task, stop}, return_when=asyncio.FIRST_COMPLETED)
        if task.done():
            stop.cancel()
            return task.result()
        task.cancel()
        with suppress(BaseException):
            await task
        raise _Stopped

    async def _find(self) -> FoundDevice | None:
        cfg = self._cfg
        # Once a scan has found the person's strap, keep to it: after a drop, the strongest
        # signal may be another person's (a carer's strap), and their heart would be read
        # against this person's baseline. A restart of the service scans again.
        address = cfg.address or self._pinned
        if address:
            self._report("ble.scanning", f"looking for {address}", state=f"looking for {address}")
            return await self._until_stopped(self._api.find(address, cfg.scan_timeout_s, cfg.adapter))
        wanted = f"a heart-rate monitor named *{cfg.name}*" if cfg.name else "a heart-rate monitor (0x180D)"
        self._report("ble.scanning", f"scanning {cfg.scan_timeout_s:g} s for {wanted}", state=f"scanning for {wanted}")
        found = await self._until_stopped(self._api.scan(cfg.scan_timeout_s, cfg.adapter))
        if cfg.name:
            found = [d for d in found if d.name and cfg.name.lower() in d.name.lower()]
        return max(found, key=lambda d: d.rssi if d.rssi is not None else -1000, default=None)

    async def _session(self) -> bool:
        """One find-connect-notify cycle; True if notifications arrived during it."""
        cfg = self._cfg
        self._session_packets = 0
        try:
            device = await self._find()
            if device is None:
                what = cfg.address or self._pinned or "any heart-rate monitor"
                self._report("ble.not_found", f"{what} not seen in {cfg.scan_timeout_s:g} s", warning=True,
                             state=f"not found: {what}")
                return False
            assert self._wake is not None
            self._wake.clear()
            client = self._api.client(device, disconnected_callback=self._wake.set,
                                      timeout_s=cfg.connect_timeout_s, adapter=cfg.adapter)
            self._report("ble.connecting", device.describe(), state=f"connecting to {device.describe()}")
            # bleak times the connection out itself; the margin only guards a stack that hangs.
            await self._until_stopped(asyncio.wait_for(client.connect(), cfg.connect_timeout_s + 5.0))
            try:
                await self._until_stopped(client.start_notify(HEART_RATE_MEASUREMENT_UUID, self._on_notify))
                self._report("ble.connected", device.describe(), state=f"connected to {device.describe()}")
                self._pinned = device.address
                await self._watch(device)
            finally:
                with suppress(Exception):
                    await asyncio.wait_for(client.disconnect(), _DISCONNECT_TIMEOUT_S)
        except _Stopped:
            raise
        except Exception as exc:  # noqa: BLE001 - every stack error means "try again later"
            text = explain_stack_error(exc, cfg.adapter)
            self._report("ble.error", text, warning=True, state=f"error: {text}")
        return self._session_packets > 0

    async def _watch(self, device: FoundDevice) -> None:
        """Wait while connected: until a drop, a stall or a stop."""
        assert self._wake is not None
        stall = self._cfg.stall_timeout_s
        self._last_packet = time.monotonic()
        while True:
            timeout = None if stall is None else max(0.0, self._last_packet + stall - time.monotonic())
            try:
                await self._until_stopped(asyncio.wait_for(self._wake.wait(), timeout))
            except asyncio.TimeoutError:
                if stall is not None and time.monotonic() - self._last_packet >= stall:
                    self._report("ble.stalled", f"{device.describe()}: no notification for {stall:g} s",
                                 warning=True, state=f"stalled: {device.describe()}")
                    return
                continue
            self._report("ble.dropped", device.describe(), warning=True, state=f"dropped: {device.describe()}")
            return
