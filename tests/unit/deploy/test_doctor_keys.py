"""``brian doctor`` checks that each private key is the one of its certificate."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from common.config import NetworkSettings, ServiceConfig, TlsSettings
from services.cli.certs import make_certs
from services.cli.doctor import diagnose
from services.cli.ports import free_base_port


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("certs")
    make_certs(out, ["router", "tool", "vision", "physio"], ["127.0.0.1"], days=2)
    return out


def _tls_checks(certs: Path, services: list[str]) -> dict[str, dict[str, str]]:
    port = free_base_port(count=1)  # nothing listens: the reachability check fails fast, in words
    tls = TlsSettings(ca=certs / "ca.pem", cert=str(certs / "{name}.pem"), key=str(certs / "{name}.key"))
    cfg = ServiceConfig(network=NetworkSettings(layout="router", router=[f"tls/127.0.0.1:{port}"], tls=tls))
    report = diagnose(cfg, timeout=0.5, services=services)
    return {c["what"]: c for c in report["checks"] if c["what"].startswith("tls ")}


def test_matching_keys_pass(certs: Path) -> None:
    checks = _tls_checks(certs, ["vision", "physio"])
    for name in ("router", "tool", "vision", "physio"):
        assert checks[f"tls {name}"]["result"] == "ok", checks[f"tls {name}"]


def test_a_key_that_is_not_the_certificates_fails_and_says_so(certs: Path, tmp_path: Path) -> None:
    mixed = tmp_path / "mixed"
    shutil.copytree(certs, mixed)
    shutil.copy(mixed / "vision.key", mixed / "physio.key")  # another pair's key, still a valid key
    checks = _tls_checks(mixed, ["vision", "physio"])
    assert checks["tls vision"]["result"] == "ok"
    bad = checks["tls physio"]
    assert bad["result"] == "fail"
    assert "does not match" in bad["detail"] and str(mixed / "physio.key") in bad["detail"], bad


def test_a_key_file_that_is_not_a_pem_key_fails_and_says_so(certs: Path, tmp_path: Path) -> None:
    mixed = tmp_path / "mixed"
    shutil.copytree(certs, mixed)
    (mixed / "physio.key").write_text("not a key\n")
    bad = _tls_checks(mixed, ["physio"])["tls physio"]
    assert bad["result"] == "fail" and "not a PEM private key" in bad["detail"], bad


def test_a_missing_key_still_fails(certs: Path, tmp_path: Path) -> None:
    mixed = tmp_path / "mixed"
    shutil.copytree(certs, mixed)
    (mixed / "physio.key").unlink()
    bad = _tls_checks(mixed, ["physio"])["tls physio"]
    assert bad["result"] == "fail" and "missing" in bad["detail"], bad
