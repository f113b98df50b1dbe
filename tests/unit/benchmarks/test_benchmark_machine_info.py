"""The machine description every benchmark's JSON line carries: how idle CPUs wait."""

from __future__ import annotations

from pathlib import Path

from benchmarks._util import cpu_idle, machine_info


def _sysfs(root: Path, driver: str | None, poll: str | None) -> Path:
    if driver is not None:
        (root / "devices/system/cpu/cpuidle").mkdir(parents=True)
        (root / "devices/system/cpu/cpuidle/current_driver").write_text(driver + "\n")
    if poll is not None:
        (root / "module/haltpoll/parameters").mkdir(parents=True)
        (root / "module/haltpoll/parameters/guest_halt_poll_ns").write_text(poll + "\n")
    return root


def test_a_guest_that_halts_at_once_is_recorded_as_such(tmp_path: Path) -> None:
    assert cpu_idle(_sysfs(tmp_path, "haltpoll", "0")) == {"driver": "haltpoll", "guest_halt_poll_ns": 0}


def test_a_polling_guest_records_how_long_it_polls(tmp_path: Path) -> None:
    assert cpu_idle(_sysfs(tmp_path, "haltpoll", "200000"))["guest_halt_poll_ns"] == 200000


def test_a_machine_without_the_files_says_none_rather_than_failing(tmp_path: Path) -> None:
    assert cpu_idle(tmp_path) == {"driver": None, "guest_halt_poll_ns": None}
    assert cpu_idle(_sysfs(tmp_path / "bare", "intel_idle", None)) == {"driver": "intel_idle", "guest_halt_poll_ns": None}


def test_an_unreadable_value_is_none_not_a_guess(tmp_path: Path) -> None:
    assert cpu_idle(_sysfs(tmp_path, "haltpoll", "lots"))["guest_halt_poll_ns"] is None


def test_every_benchmark_line_carries_it() -> None:
    assert set(machine_info()["cpu_idle"]) == {"driver", "guest_halt_poll_ns"}
