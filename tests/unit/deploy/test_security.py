"""The router layout config, the TLS keys and the ACL generated from the catalogue."""

from __future__ import annotations

import pytest

from common import topics
from common.config import ConfigError, NetworkSettings, ServiceConfig, TlsSettings, load_config
from common.security import OPERATOR, TOOL, acl_config, may_publish, published_keys, tls_keys

TLS = TlsSettings(ca="/c/ca.pem", cert="/c/{name}.pem", key="/c/{name}.key")


def test_router_layout_makes_every_service_a_client_of_the_router_with_its_own_certificate() -> None:
    net = NetworkSettings(layout="router", router=["tls/10.0.0.2:7447"], tls=TLS)
    z = net.for_service("vision")
    assert (z.mode, z.connect, z.listen) == ("client", ["tls/10.0.0.2:7447"], [])
    assert z.extra["transport/link/tls/connect_certificate"] == "/c/vision.pem"
    assert z.extra["transport/link/tls/enable_mtls"] is True
    assert net.for_tool().extra["transport/link/tls/connect_private_key"] == "/c/tool.key"
    r = net.for_router()
    assert r.mode == "router" and r.listen == ["tls/10.0.0.2:7447"] and r.extra["access_control"]["enabled"]
    z.to_zenoh()  # every key is one zenoh 1.10 accepts
    r.to_zenoh()


def test_tls_endpoints_without_certificates_and_a_router_layout_without_a_router_are_errors() -> None:
    with pytest.raises(ValueError, match="network.tls"):
        NetworkSettings(layout="router", router=["tls/h:7447"])
    with pytest.raises(ValueError, match="network.router"):
        NetworkSettings(layout="router")


def test_the_mesh_layout_is_unchanged() -> None:
    z = NetworkSettings(base_port=7460).for_service("vision")
    assert z.mode == "peer" and z.listen == ["tcp/127.0.0.1:7460"] and z.extra == {}


def test_acl_lets_each_service_publish_only_its_catalogue_streams() -> None:
    for t in topics.TOPICS:
        for role in (*topics.SERVICES, TOOL, OPERATOR):
            assert may_publish(role, t.key("r1")) == (role == t.service), (role, t.key("r1"))
    assert published_keys("deliberation") == sorted(
        f"brian/*/deliberation/{t.stream}" for t in topics.TOPICS if t.service == "deliberation")


def test_only_deliberation_may_command_actuation() -> None:
    for key in (topics.DELIB_BEHAVIOUR.key("r"), topics.DELIB_STOP.key("r")):
        assert [r for r in (*topics.SERVICES, TOOL, OPERATOR) if may_publish(r, key)] == ["deliberation"]
    acl = acl_config()
    assert acl["default_permission"] == "deny"
    assert {s["id"] for s in acl["subjects"]} == {*topics.SERVICES, TOOL, OPERATOR}
    puts = [r for r in acl["rules"] if "put" in r["messages"] and "ingress" in r["flows"]]
    for r in puts:
        svc = r["id"].removesuffix("_publish")
        assert all(k.split("/")[2] == svc for k in r["key_exprs"])


def test_the_robot_and_edge_profiles_load_and_env_overrides_the_router(monkeypatch) -> None:
    monkeypatch.setenv("BRIAN_NETWORK__ROUTER", '["tls/192.168.1.5:7447"]')
    for profile in ("robot", "edge"):
        cfg = load_config(ServiceConfig, "tool", profile=profile)
        assert cfg.network.layout == "router" and cfg.network.router == ["tls/192.168.1.5:7447"]
        assert cfg.network.for_service("actuation").mode == "client"


def test_tls_keys_name_the_files_of_the_process() -> None:
    keys = tls_keys(TLS, "router")
    assert keys["transport/link/tls/listen_certificate"] == "/c/router.pem"
    assert keys["transport/link/tls/root_ca_certificate"] == "/c/ca.pem"


def test_certs_are_signed_by_the_ca_and_named_after_the_process(tmp_path) -> None:
    from cryptography import x509

    from services.cli.certs import make_certs

    make_certs(tmp_path, names=["vision", "router"], sans=["10.1.2.3", "edge.local"])
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.pem").read_bytes())
    router = x509.load_pem_x509_certificate((tmp_path / "router.pem").read_bytes())
    router.verify_directly_issued_by(ca)
    assert router.subject.rfc4514_string() == "CN=router"
    san = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "edge.local" in san.get_values_for_type(x509.DNSName)
    assert (tmp_path / "vision.key").stat().st_mode & 0o077 == 0


def test_doctor_reports_a_refused_endpoint_in_words(tmp_path) -> None:
    from services.cli.doctor import diagnose
    from services.cli.ports import free_base_port

    port = free_base_port(count=1)
    cfg = ServiceConfig(network=NetworkSettings(layout="router", router=[f"tcp/127.0.0.1:{port}"]))
    report = diagnose(cfg, timeout=0.5)
    reach = [c for c in report["checks"] if c["what"].startswith("reach")]
    assert reach[0]["result"] == "fail" and "refused" in reach[0]["detail"]
    assert report["connect"]["every host (services and tools)"] == [f"tcp/127.0.0.1:{port}"]


@pytest.mark.parametrize("kwargs, problem", [
    ({"days": 0}, "days must be"),
    ({"days": -5}, "days must be"),
    ({"names": ["vision", ""]}, "certificate name ''"),
    ({"names": ["../evil"]}, "certificate name '../evil'"),
    ({"names": ["ca"]}, "'ca' is the CA's"),
    ({"names": ["vision"], "sans": ["edge.local", ""]}, "empty host name"),
])
def test_make_certs_refuses_bad_arguments_before_writing_anything(tmp_path, kwargs, problem) -> None:
    from services.cli.certs import make_certs

    out = tmp_path / "certs"
    with pytest.raises(ValueError, match=problem):
        make_certs(out, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_a_stalled_peer_can_hold_a_publishing_loop_for_a_second_not_zenohs_five() -> None:
    key = "transport/link/tx/queue/congestion_control/block/wait_before_close"
    assert NetworkSettings(base_port=7460).for_service("vision").to_zenoh().get_json(key) == "1000000"
    from common.config import ZenohSettings

    assert ZenohSettings(block_close_ms=250).to_zenoh().get_json(key) == "250000"
