"""Every service honours the service contract: declared topics, typed config, named backends."""

from __future__ import annotations

import pytest

from common import topics
from common.backends import BackendRegistry
from common.config import ConfigError, load_config
from common.service import Service
from services.registry import service_class

SERVICE_NAMES = list(topics.SERVICES)
REGISTRIES = {
    "vision": ("services.vision.detectors", "DETECTORS", "detector"),
    "speech": ("services.speech.recognizers", "RECOGNIZERS", "recognizer"),
    "physio": ("services.physio.sources", "SOURCES", "source"),
    "deliberation": ("services.deliberation.policies", "POLICIES", "policy"),
    "actuation": ("services.actuation.drivers", "DRIVERS", "driver"),
}


@pytest.mark.parametrize("name", SERVICE_NAMES)
def test_a_service_only_publishes_its_own_catalogued_streams(name: str) -> None:
    cls = service_class(name)
    assert issubclass(cls, Service) and cls.name == name
    for t in cls.outputs:
        assert t in topics.TOPICS and t.service == name
    for t in cls._topic_handlers:
        assert t in topics.TOPICS
    for q in cls._query_handlers:
        assert q in topics.QUERYABLES and q.service == name


@pytest.mark.parametrize("name", SERVICE_NAMES)
def test_a_service_configures_from_the_profiles_without_network(name: str, monkeypatch, tmp_path,
                                                                stage1_policy) -> None:
    monkeypatch.setenv("BRIAN_COMMON__DATA_DIR", str(tmp_path))
    monkeypatch.setenv("BRIAN_DELIBERATION__LEARNED__STAGE1_FILE", str(stage1_policy))  # not trained here
    cls = service_class(name)
    for profile in ("local", "test"):
        cfg = load_config(cls.config_class, name, profile=profile)
        svc = cls(cfg)
        assert svc.bus is None and svc.state == "created"
        svc.configure()
        assert svc.bus is None
        assert svc.backends(), "a service reports the backends it chose"


@pytest.mark.parametrize("name", sorted(REGISTRIES))
def test_every_backend_registry_lists_a_simulated_default_and_rejects_unknown_names(name: str) -> None:
    module, attr, field = REGISTRIES[name]
    registry: BackendRegistry = getattr(__import__(module, fromlist=[attr]), attr)
    cfg = service_class(name).config_class()
    default = getattr(getattr(cfg, name), field)
    assert default in registry.names
    registry.load(default)
    with pytest.raises(ConfigError, match="valid:"):
        registry.load("no-such-backend")


def test_an_unknown_backend_name_fails_at_configure_with_the_valid_names(monkeypatch) -> None:
    monkeypatch.setenv("BRIAN_PHYSIO__SOURCE", "carrier-pigeon")
    cls = service_class("physio")
    svc = cls(load_config(cls.config_class, "physio", profile="local"))
    with pytest.raises(ConfigError, match="carrier-pigeon.*valid: .*sim"):
        svc.configure()


def test_the_environment_overrides_the_profile_and_typos_are_errors(monkeypatch) -> None:
    cls = service_class("deliberation")
    monkeypatch.setenv("BRIAN_COMMON__TIME_SCALE", "12.5")
    monkeypatch.setenv("BRIAN_DELIBERATION__IDLE_TIMEOUT_S", "7")
    cfg = load_config(cls.config_class, "deliberation", profile="local")
    assert cfg.common.time_scale == 12.5 and cfg.deliberation.idle_timeout_s == 7
    monkeypatch.setenv("BRIAN_DELIBERATION__IDLE_TIMEOUT", "7")
    with pytest.raises(ConfigError, match="idle_timeout"):
        load_config(cls.config_class, "deliberation", profile="local")


def test_a_broken_config_file_names_the_file_and_the_problem(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("common: {time_scale: -3}\n")
    with pytest.raises(ConfigError, match="bad.yaml.*time_scale"):
        load_config(service_class("vision").config_class, "vision", path=bad)
    bad.write_text("common: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(service_class("vision").config_class, "vision", path=bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(service_class("vision").config_class, "vision", path=tmp_path / "missing.yaml")


def test_every_zenoh_session_has_multicast_scouting_off_and_explicit_loopback_endpoints() -> None:
    from common.config import ServiceConfig

    for profile in ("local", "test"):
        cfg = load_config(ServiceConfig, "tool", profile=profile)
        for name in SERVICE_NAMES:
            z = cfg.zenoh_for(name)
            assert z.multicast_scouting is False
            assert all("127.0.0.1" in e for e in z.listen + z.connect)
            zc = z.to_zenoh()
            assert zc.get_json("scouting/multicast/enabled") == "false"


def test_the_data_directory_follows_xdg_and_ignores_an_empty_or_relative_value(monkeypatch, tmp_path) -> None:
    from pathlib import Path

    from common.config import CommonSettings

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert CommonSettings().data_dir == tmp_path / "brian"
    for ignored in ("", "relative/dir"):  # the XDG spec: such values are to be ignored
        monkeypatch.setenv("XDG_DATA_HOME", ignored)
        assert CommonSettings().data_dir == Path.home() / ".local" / "share" / "brian"


@pytest.mark.parametrize("text, problem", [
    (b"services: [vision, speech]\n", "services must be a mapping"),
    (b"deploy: [vision]\n", "deploy must be a mapping"),
    (b"common: {robot: brian1}\nnetwork: tcp\n", "network must be a mapping"),
    (b"common:\n  robot: caf\xe9\n", "not UTF-8"),
    (b"1: a\nfoo: b\n", r"unknown top-level sections \['1', 'foo'\]"),
])
def test_a_profile_of_the_wrong_shape_or_encoding_is_a_config_error_naming_the_file(
        tmp_path, text: bytes, problem: str) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(text)
    with pytest.raises(ConfigError, match=f"bad.yaml.*{problem}"):
        load_config(service_class("vision").config_class, "vision", path=bad)


@pytest.mark.parametrize("text, problem", [
    ("deploy: [vision]\n", "deploy must be a mapping"),
    ("deploy: {services: vision}\n", "deploy.services: Input should be a valid list"),
    ("deploy: {services: [vision, teleporter]}\n", "unknown service 'teleporter'"),
    ("deploy: {servics: [vision]}\n", "deploy.servics: Extra inputs are not permitted"),
])
def test_the_deploy_section_is_checked_and_names_the_file(tmp_path, text: str, problem: str) -> None:
    from common.config import deploy_settings

    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=f"bad.yaml.*{problem}"):
        deploy_settings(path=bad)


def test_the_deploy_section_lists_the_services_of_a_host() -> None:
    from common.config import deploy_settings

    assert deploy_settings(profile="robot").services == ["vision", "speech", "physio", "actuation"]
    assert deploy_settings(profile="local").services == []
