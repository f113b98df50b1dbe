"""What an operator is told when something is wrong: one line naming it, never a traceback.

Found by a review of the deployment path (session 11): brackets in a message were eaten as
markup, a tool with no router printed a traceback, a missing certificate was not named, host
names kept their spaces, and a certificate could outlive its CA while doctor said ok.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pytest
import typer
from cryptography import x509
from rich.console import Console
from typer.testing import CliRunner

from common.config import ConfigError, NetworkSettings, ServiceConfig, TlsSettings, ZenohSettings
from services.cli.certs import make_certs
from services.cli.doctor import diagnose
from services.cli.main import app
from services.cli.options import say_error, tool_bus
from services.cli.ports import free_base_port

runner = CliRunner()


def test_an_error_keeps_its_square_brackets() -> None:
    console = Console(record=True, width=200)
    say_error(console, "robot id 'a/b' must match ^[a-z0-9][a-z0-9_-]{0,31}$")
    assert "^[a-z0-9][a-z0-9_-]{0,31}$" in console.export_text()


def test_a_bad_robot_id_from_the_environment_is_shown_whole(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BRIAN_COMMON__ROBOT", "a/b")
    result = runner.invoke(app, ["status"])
    assert result.exit_code == 2
    assert "[a-z0-9][a-z0-9_-]" in result.stderr.replace("\n", "")
    assert "Traceback" not in result.output


def test_a_tool_that_finds_no_router_says_so_in_one_line_and_exits_1() -> None:
    console = Console(record=True, width=300)
    port = free_base_port(count=1)  # nothing listens there
    settings = ZenohSettings(mode="client", connect=[f"tcp/127.0.0.1:{port}"], extra={"connect/timeout_ms": 300})
    with pytest.raises(typer.Exit) as caught, tool_bus("brian-test", settings, "router", console):
        pass
    assert caught.value.exit_code == 1
    text = console.export_text()
    assert text.startswith("error: cannot open a session on the bus (router layout):")
    assert f"127.0.0.1:{port}" in text and "Traceback" not in text and " at /" not in text


def test_a_certificate_file_that_is_not_there_is_named(tmp_path: Path) -> None:
    missing = tmp_path / "certs" / "ca.pem"
    settings = ZenohSettings(mode="client", connect=["tls/127.0.0.1:7447"],
                             extra={"transport/link/tls/root_ca_certificate": str(missing)})
    with pytest.raises(ConfigError, match=rf"root_ca_certificate: cannot read {missing}: No such file"):
        settings.check_files()
    console = Console(record=True, width=300)
    with pytest.raises(typer.Exit) as caught, tool_bus("brian-test", settings, "router", console):
        pass
    assert caught.value.exit_code == 2 and str(missing) in console.export_text()


def _san_names(cert_file: Path) -> set[str]:
    cert = x509.load_pem_x509_certificate(cert_file.read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    return {str(v) for v in san.get_values_for_type(x509.DNSName)} | {
        str(v) for v in san.get_values_for_type(x509.IPAddress)}


def test_host_names_are_trimmed_and_checked(tmp_path: Path) -> None:
    make_certs(tmp_path, ["router"], ["192.168.1.20", " edge.local "], days=2)
    assert {"192.168.1.20", "edge.local"} <= _san_names(tmp_path / "router.pem")
    with pytest.raises(ValueError, match="'not a host!' is neither an IP address nor a host name"):
        make_certs(tmp_path / "bad", ["router"], ["not a host!"], days=2)
    assert not (tmp_path / "bad").exists()


def test_a_certificate_never_outlives_its_ca_and_doctor_says_when_the_chain_ends(tmp_path: Path) -> None:
    make_certs(tmp_path, ["router", "tool"], days=1)  # a CA of one day...
    make_certs(tmp_path, ["router", "tool"], days=800)  # ...reused for certificates asked for 800
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.pem").read_bytes())
    router = x509.load_pem_x509_certificate((tmp_path / "router.pem").read_bytes())
    assert router.not_valid_after_utc <= ca.not_valid_after_utc
    port = free_base_port(count=1)
    tls = TlsSettings(ca=tmp_path / "ca.pem", cert=str(tmp_path / "{name}.pem"), key=str(tmp_path / "{name}.key"))
    cfg = ServiceConfig(network=NetworkSettings(layout="router", router=[f"tls/127.0.0.1:{port}"], tls=tls))
    checks = {c["what"]: c for c in diagnose(cfg, timeout=0.5, services=[])["checks"]}
    end = (dt.datetime.now(dt.timezone.utc) + dt.timedelta(days=1)).strftime("%Y-%m")
    assert checks["tls ca"]["result"] == "ok" and end in checks["tls ca"]["detail"]
