"""The ble source against fake BLE stacks: scanning, connecting, parsing, garbage, drops, reconnects."""

from __future__ import annotations

import asyncio
import inspect
from types import SimpleNamespace
from typing import Any

import pytest

from common.config import ConfigError
from services.physio.config import BleSettings, PhysioSettings
from services.physio.hrp import HEART_RATE_MEASUREMENT_UUID, HEART_RATE_SERVICE_UUID
from services.physio.sources.ble import BleakApi, BleSource, FoundDevice, load_api
from services.physio.sources.fake_ble import FakeBleApi, encode_measurement

FAST = {"reconnect_delay_s": 0.01, "reconnect_max_delay_s": 0.04, "scan_timeout_s": 0.5}


def make(host, api, **ble) -> BleSource:
    host.settings = PhysioSettings(ble=BleSettings(**{**FAST, **ble}))
    return BleSource(host, host.settings, api=api)


@pytest.fixture
def running():
    made: list[BleSource] = []

    def start(src: BleSource) -> BleSource:
        made.append(src)
        src.start()
        return src

    yield start
    for s in made:
        s.close()
        assert not s.running, "the BLE thread ends on close"


def test_a_scan_finds_the_strongest_heart_rate_monitor_and_its_readings_reach_the_loop(host, running) -> None:
    api = FakeBleApi(auto=False, devices=[
        {"address": "AA:00:00:00:00:01", "name": "Far strap", "rssi": -90},
        {"address": "AA:00:00:00:00:02", "name": "Near strap", "rssi": -40},
        {"address": "AA:00:00:00:00:03", "name": "Headphones", "rssi": -20, "heart_rate": False},
    ])
    running(make(host, api))
    client = api.wait_client()
    assert client.device.address == "AA:00:00:00:00:02"
    for bpm, contact in [(71, True), (72, None), (300, True), (73, False)]:
        client.notify(encode_measurement(bpm, contact=contact))
    host.run_until(lambda: len(host.readings) == 4, what="four readings")
    assert [(b, c) for _, b, c in host.readings] == [(71, True), (72, None), (300, True), (73, False)]
    times = [t for t, _, _ in host.readings]
    assert times == sorted(times) and times[0] > 0, "stamped in world time on arrival"
    assert host.off_loop_calls == 0, "every hand-over ran on the loop, never on the BLE thread"
    host.run_until(lambda: "ble.connected" in host.event_names())
    assert host.core.pipeline.counters["out_of_range"] == 1 and host.core.pipeline.counters["no_contact"] == 1


def test_connecting_by_address_skips_the_scan_and_an_absent_address_is_retried(host, running) -> None:
    api = FakeBleApi(auto=False, devices=[{"address": "AA:00:00:00:00:09", "name": "Mine", "rssi": -70}])
    src = running(make(host, api, address="aa:00:00:00:00:09"))
    assert api.wait_client().device.name == "Mine"
    src.close()
    missing = FakeBleApi(auto=False)
    running(make(host, missing, address="11:22:33:44:55:66"))
    host.run_until(lambda: host.event_names().count("ble.not_found") >= 2, what="two failed searches")
    assert missing.clients == []


def test_a_name_filter_picks_only_matching_monitors(host, running) -> None:
    api = FakeBleApi(auto=False, devices=[
        {"address": "AA:00:00:00:00:01", "name": "Garmin HRM", "rssi": -30},
        {"address": "AA:00:00:00:00:02", "name": "Polar H10 1234", "rssi": -80},
    ])
    running(make(host, api, name="polar"))
    assert api.wait_client().device.name == "Polar H10 1234"


def test_malformed_packets_are_counted_errors_and_good_ones_around_them_still_count(host, running) -> None:
    api = FakeBleApi(auto=False)
    running(make(host, api))
    client = api.wait_client()
    packets = [
        encode_measurement(70),
        b"",                                  # empty
        bytes([0x01, 0x48]),                  # uint16 announced, one byte sent
        encode_measurement(71) + b"\x00",     # trailing byte with no RR flag
        bytes([0x10, 0x48, 0x00]),            # half an RR-interval
        encode_measurement(72, energy_kj=1000, rr_intervals_s=[0.8, 0.82], uint16=True),
    ]
    for p in packets:
        client.notify(p)
    host.run_until(lambda: len(host.readings) + len(host.errors) == len(packets), what="every packet handled")
    assert [b for _, b, _ in host.readings] == [70, 72]
    assert [r for r, _ in host.errors] == ["ble.malformed"] * 4
    assert all("packet" in d or "empty" in d for _, d in host.errors), host.errors


def test_a_dropped_link_is_reported_and_re_made_and_readings_continue(host, running) -> None:
    api = FakeBleApi(auto=False)
    running(make(host, api))
    first = api.wait_client(1)
    first.notify(encode_measurement(70))
    host.run_until(lambda: len(host.readings) == 1)
    first.drop()
    second = api.wait_client(2)
    second.notify(encode_measurement(75))
    host.run_until(lambda: len(host.readings) == 2, what="a reading after the reconnect")
    host.run_until(lambda: host.event_names().count("ble.connected") == 2)
    names = host.event_names()
    second_connect = [i for i, n in enumerate(names) if n == "ble.connected"][1]
    assert names.index("ble.dropped") < second_connect


def test_failed_connections_back_off_and_then_succeed(host, running) -> None:
    api = FakeBleApi(auto=False, fail_connects=3)
    running(make(host, api))
    api.wait_client(4)
    host.run_until(lambda: "ble.connected" in host.event_names())
    errors = [d for e, d in host.events if e == "ble.error"]
    assert len(errors) == 3 and all("refused" in d for d in errors)
    assert api.connect_attempts == 4


def test_a_silent_link_is_treated_as_stalled_and_re_made(host, running) -> None:
    api = FakeBleApi(auto=False)
    running(make(host, api, stall_timeout_s=0.05))
    api.wait_client(1)
    api.wait_client(2)
    host.run_until(lambda: "ble.stalled" in host.event_names())


def test_a_scripted_strap_streams_by_itself_and_a_scripted_drop_recovers(host, running) -> None:
    api = FakeBleApi(bpm=[70, 71, 72, 73], interval_s=0.002, drop_after=10, drops=1)
    running(make(host, api))
    host.run_until(lambda: len(host.readings) >= 30, what="thirty readings")
    assert "ble.dropped" in host.event_names() and len(api.clients) == 2
    assert {b for _, b, _ in host.readings} == {70, 71, 72, 73}


def test_closing_mid_scan_ends_the_thread_at_once_and_nothing_reaches_the_host_afterwards(host) -> None:
    class SlowScan(FakeBleApi):
        async def scan(self, timeout_s: float, adapter: str | None) -> list[FoundDevice]:
            self.scans += 1
            await asyncio.Event().wait()  # never returns by itself
            return []

    api = SlowScan(auto=False)
    src = make(host, api)
    src.start()
    host.run_until(lambda: "ble.scanning" in host.event_names())
    src.close()
    assert not src.running
    host.drain()
    assert host.event_names()[-1] == "ble.stopped" and host.readings == []


def test_unknown_or_misconfigured_ble_apis_fail_at_configure_naming_the_problem() -> None:
    with pytest.raises(ConfigError, match="unknown BLE api 'bluetooth'; valid: bleak, fake"):
        load_api("bluetooth", {})
    with pytest.raises(ConfigError, match="no_such_module"):
        load_api("no_such_module:Api", {})
    with pytest.raises(ConfigError, match="rejects its api_options"):
        load_api("fake", {"colour": "blue"})
    assert isinstance(load_api("fake", {"bpm": [60]}), FakeBleApi)


def test_ble_settings_reject_a_max_delay_below_the_first_delay() -> None:
    with pytest.raises(ValueError, match="reconnect_max_delay_s"):
        BleSettings(reconnect_delay_s=10, reconnect_max_delay_s=1)


# --- BleakApi: our adapter over bleak itself, driven by a fake bleak module ---------------------


class _FakeBleakClient:
    instances: list[_FakeBleakClient] = []

    def __init__(self, address_or_ble_device: Any, disconnected_callback: Any = None, services: Any = None, *,
                 timeout: float = 30, **kwargs: Any) -> None:
        self.target = address_or_ble_device
        self.disconnected_callback = disconnected_callback
        self.kwargs = {"timeout": timeout, **kwargs}
        self.callback = None
        _FakeBleakClient.instances.append(self)

    async def connect(self, **kwargs: Any) -> None:
        self.loop = asyncio.get_running_loop()

    async def start_notify(self, char_specifier: Any, callback: Any, **kwargs: Any) -> None:
        assert char_specifier == HEART_RATE_MEASUREMENT_UUID
        self.callback = callback

    async def disconnect(self) -> None:
        pass

    def send(self, data: bytes) -> None:
        self.loop.call_soon_threadsafe(self.callback, SimpleNamespace(uuid=HEART_RATE_MEASUREMENT_UUID), bytearray(data))

    def lose_link(self) -> None:
        self.loop.call_soon_threadsafe(self.disconnected_callback, self)


def _adv(name: str | None, rssi: int, uuids: list[str]) -> Any:
    return SimpleNamespace(local_name=name, rssi=rssi, service_uuids=uuids)


class _FakeBleakScanner:
    calls: list[dict[str, Any]] = []

    @staticmethod
    async def discover(timeout: float = 5.0, *, return_adv: bool = False, **kwargs: Any) -> Any:
        _FakeBleakScanner.calls.append({"timeout": timeout, "return_adv": return_adv, **kwargs})
        strap = SimpleNamespace(address="C0:FF:EE:00:00:01", name=None)
        phone = SimpleNamespace(address="C0:FF:EE:00:00:02", name="Phone")
        return {
            strap.address: (strap, _adv("TICKR 1A2B", -55, [HEART_RATE_SERVICE_UUID.upper()])),
            phone.address: (phone, _adv("Phone", -30, ["0000180f-0000-1000-8000-00805f9b34fb"])),
        }

    @staticmethod
    async def find_device_by_address(device_identifier: str, timeout: float = 10.0, **kwargs: Any) -> Any:
        # The strap is in range (the reconnection after a drop looks for it by its address).
        return SimpleNamespace(address="C0:FF:EE:00:00:01", name="TICKR 1A2B") \
            if device_identifier.upper() == "C0:FF:EE:00:00:01" else None


def _bleak_api() -> BleakApi:
    api = BleakApi()
    api._bleak = SimpleNamespace(BleakScanner=_FakeBleakScanner, BleakClient=_FakeBleakClient)  # type: ignore[assignment]
    return api


def test_bleak_api_filters_the_scan_by_advertised_service_and_streams_through_a_fake_bleak(host, running) -> None:
    _FakeBleakClient.instances.clear()
    running(make(host, _bleak_api(), adapter="hci1"))
    host.run_until(lambda: "ble.connected" in host.event_names())
    (client,) = _FakeBleakClient.instances
    assert client.target.address == "C0:FF:EE:00:00:01", "the phone does not advertise 0x180D"
    assert client.kwargs == {"timeout": 20.0, "bluez": {"adapter": "hci1"}}
    assert _FakeBleakScanner.calls[-1]["service_uuids"] == [HEART_RATE_SERVICE_UUID]
    client.send(encode_measurement(66, contact=True, rr_intervals_s=[0.9]))
    host.run_until(lambda: host.readings, what="a reading through bleak's callback")
    assert host.readings[0][1:] == (66, True)
    client.lose_link()
    host.run_until(lambda: "ble.dropped" in host.event_names() and len(_FakeBleakClient.instances) == 2,
                   what="a drop seen through bleak's disconnected callback, then a new client")


def test_bleak_api_calls_match_the_installed_bleak_signatures() -> None:
    bleak = pytest.importorskip("bleak")
    inspect.signature(bleak.BleakScanner.discover).bind(
        timeout=1.0, return_adv=True, service_uuids=[HEART_RATE_SERVICE_UUID], bluez={"adapter": "hci0"})
    inspect.signature(bleak.BleakScanner.find_device_by_address).bind("AA", timeout=1.0, bluez={"adapter": "hci0"})
    inspect.signature(bleak.BleakClient.__init__).bind(
        None, "AA", disconnected_callback=lambda c: None, timeout=1.0, bluez={"adapter": "hci0"})
    inspect.signature(bleak.BleakClient.start_notify).bind(None, HEART_RATE_MEASUREMENT_UUID, lambda c, d: None)


def test_after_a_drop_a_scanned_strap_is_reconnected_by_its_address_not_by_the_strongest_signal(
        host, running) -> None:
    # Two straps in range: the player's, and a carer's. Without ble.address the first scan takes
    # the strongest; a reconnection must not move to someone else's heart mid-game.
    from services.physio.sources.ble import FoundDevice

    api = FakeBleApi(auto=False, devices=[
        {"address": "AA:00:00:00:00:01", "name": "Polar H10 (player)", "rssi": -45},
        {"address": "AA:00:00:00:00:02", "name": "Polar H10 (carer)", "rssi": -70},
    ])
    running(make(host, api, reconnect_delay_s=0.01, reconnect_max_delay_s=0.04, scan_timeout_s=0.5))
    first = api.wait_client()
    assert first.device.name == "Polar H10 (player)"
    host.run_until(lambda: "ble.connected" in host.event_names())
    api.devices = [(FoundDevice("AA:00:00:00:00:01", "Polar H10 (player)", -85), True),
                   (FoundDevice("AA:00:00:00:00:02", "Polar H10 (carer)", -50), True)]
    first.drop()
    again = api.wait_client(2)
    assert again.device.address == "AA:00:00:00:00:01"
