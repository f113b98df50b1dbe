"""The systemd units let the services write where they write.

The units run with ``ProtectSystem=strict`` and ``ProtectHome=true``: only the unit's
``ReadWritePaths``, ``StateDirectory``, ``CacheDirectory``, ``LogsDirectory`` (and the private
``/tmp``) are writable. This test reads each unit and ``brian.env.example`` (what
``EnvironmentFile=/etc/brian/brian.env`` is made from), loads every service's config the way the
unit starts it (its profile, that environment, ``HOME`` a home folder systemd hides), and checks
each folder a service writes to is inside a writable path.
"""

from __future__ import annotations

import os
import shlex
from collections import defaultdict
from pathlib import Path, PurePosixPath

import pytest

from common.config import ServiceConfig, deploy_settings, load_config
from common.topics import SERVICES

ROOT = Path(__file__).resolve().parents[3]
UNITS = ROOT / "deploy" / "systemd"
ENV_EXAMPLE = UNITS / "brian.env.example"
# Keys of any service's config whose value is a file or folder it writes (None: under data_dir).
WRITTEN = {"data_dir", "cache_dir", "output_dir", "store_file", "stage1_file", "record_to"}


def parse_unit(path: Path) -> dict[str, dict[str, list[str]]]:
    """A unit file as section -> key -> every value (keys repeat in units, so no configparser)."""
    out: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    section = ""
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1]
            continue
        key, _, value = line.partition("=")
        out[section][key.strip()].append(value.strip())
    return out


def env_file(path: Path) -> dict[str, str]:
    env = {}
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if line and not line.startswith("#"):
            key, _, value = line.partition("=")
            value = value.strip()
            if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":  # systemd drops the quotes
                value = value[1:-1]
            env[key.strip()] = value
    return env


def unit_env(unit: dict[str, dict[str, list[str]]]) -> dict[str, str]:
    env: dict[str, str] = {}
    for f in unit["Service"]["EnvironmentFile"]:
        assert f.lstrip("-") == "/etc/brian/brian.env", f"unexpected EnvironmentFile {f}"
        env.update(env_file(ENV_EXAMPLE))
    for line in unit["Service"]["Environment"]:
        for item in shlex.split(line):
            key, _, value = item.partition("=")
            env[key] = value
    return env


def writable_roots(unit: dict[str, dict[str, list[str]]]) -> list[PurePosixPath]:
    svc = unit["Service"]
    roots = [PurePosixPath(p.lstrip("-")) for line in svc["ReadWritePaths"] for p in line.split()]
    for key, base in (("StateDirectory", "/var/lib"), ("CacheDirectory", "/var/cache"), ("LogsDirectory", "/var/log")):
        roots += [PurePosixPath(base) / d for line in svc[key] for d in line.split()]
    if svc["PrivateTmp"] == ["true"]:
        roots.append(PurePosixPath("/tmp"))
    return roots


def inside(path: PurePosixPath, roots: list[PurePosixPath]) -> bool:
    return any(path == r or r in path.parents for r in roots)


def _argv_option(argv: list[str], option: str) -> str | None:
    return argv[argv.index(option) + 1] if option in argv else None


UNIT_FILES = sorted(UNITS.glob("*.service"))


def test_there_are_three_units() -> None:
    assert [p.name for p in UNIT_FILES] == ["brian-edge.service", "brian-robot.service", "brian-router.service"]


@pytest.mark.parametrize("path", UNIT_FILES, ids=lambda p: p.stem)
def test_every_folder_a_service_writes_is_writable_under_the_units_sandbox(
        path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    unit = parse_unit(path)
    svc = unit["Service"]
    assert svc["ProtectSystem"] == ["strict"] and svc["ProtectHome"] == ["true"]
    roots = writable_roots(unit)
    argv = shlex.split(svc["ExecStart"][0])
    workdir = PurePosixPath(svc["WorkingDirectory"][0]) if svc["WorkingDirectory"] else PurePosixPath("/")
    problems = []
    if not inside(workdir, roots):
        problems.append(f"WorkingDirectory {workdir} (relative paths land there)")
    log_dir = _argv_option(argv, "--log-dir")
    if log_dir and not inside(PurePosixPath(log_dir), roots):
        problems.append(f"--log-dir {log_dir}")

    # The service's environment, and nothing from this test's own (HOME is a hidden home folder).
    for name in list(os.environ):
        if name.startswith(("BRIAN_", "XDG_")):
            monkeypatch.delenv(name)
    monkeypatch.setenv("HOME", "/home/brian")
    for key, value in unit_env(unit).items():
        monkeypatch.setenv(key, value)

    profile = _argv_option(argv, "--profile")
    assert profile, f"{path.name} starts brian without --profile"
    if argv[1] == "up":
        services = deploy_settings(profile).services or list(SERVICES)
    else:
        services = []
        load_config(ServiceConfig, "tool", profile=profile)  # brian router: the profile loads
    from services.registry import service_class

    for name in services:
        cfg = load_config(service_class(name).config_class, name, profile=profile)
        written = []
        stack = [cfg.model_dump()]
        while stack:
            item = stack.pop()
            for key, value in item.items():
                if isinstance(value, dict):
                    stack.append(value)
                elif key in WRITTEN and value is not None:
                    written.append((key, PurePosixPath(workdir) / str(value)))
        if name == "speech":
            from services.speech.tts import default_cache_dir

            if cfg.speech.sim_audio.cache_dir is None:  # type: ignore[attr-defined]
                written.append(("speech cache", PurePosixPath(str(default_cache_dir()))))
        problems += [f"{name} {key} {p}" for key, p in written if not inside(p, roots)]
    assert not problems, f"{path.name}: not writable under its sandbox ({[str(r) for r in roots]}): {problems}"


@pytest.mark.parametrize("path", UNIT_FILES, ids=lambda p: p.stem)
def test_systemd_never_stops_restarting_a_unit(path: Path) -> None:
    unit = parse_unit(path)
    assert unit["Service"]["Restart"] == ["always"]
    assert unit["Unit"]["StartLimitIntervalSec"] == ["0"], "after 5 quick exits systemd would stop restarting"


@pytest.mark.parametrize("unit", sorted(UNITS.glob("*.service")), ids=lambda p: p.name)
def test_every_unit_starts_after_the_network_and_the_clock(unit: Path) -> None:
    u = parse_unit(unit)["Unit"]
    assert {"network-online.target", "time-sync.target"} <= set(u["After"]) & set(u["Wants"])


def test_the_logs_the_units_write_are_rotated_in_place() -> None:
    rules = (UNITS / "brian.logrotate").read_text()
    for unit in UNITS.glob("*.service"):
        u = parse_unit(unit)["Service"]
        if "--log-dir" in u["ExecStart"][0]:  # the router logs to the journal
            assert u["LogsDirectory"] == ["brian"] and "--log-dir /var/log/brian" in u["ExecStart"][0]
    assert "/var/log/brian/*.log {" in rules
    assert "copytruncate" in rules  # the services hold their logs open: moving them would lose what follows
