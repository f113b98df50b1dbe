"""Only the router's certificate can be a TLS server: roles' certificates are client-only.

A client checks the server certificate's name and its extended key usage; if every certificate
named the router's addresses and allowed serverAuth, ``tool.pem`` (on both hosts) or any
service's could pose as the router.
"""

from __future__ import annotations

import pytest

from common.security import OPERATOR, ROLES, ROUTER, TOOL


def _load(path):
    from cryptography import x509

    return x509.load_pem_x509_certificate(path.read_bytes())


def _eku(cert):
    from cryptography import x509

    return list(cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value)


def test_role_certificates_are_client_only_and_name_no_host(tmp_path) -> None:
    from cryptography import x509
    from cryptography.x509.oid import ExtendedKeyUsageOID

    from services.cli.certs import make_certs

    make_certs(tmp_path, sans=["10.1.2.3"])
    for role in ROLES:
        cert = _load(tmp_path / f"{role}.pem")
        assert _eku(cert) == [ExtendedKeyUsageOID.CLIENT_AUTH], role
        with pytest.raises(x509.ExtensionNotFound):
            cert.extensions.get_extension_for_class(x509.SubjectAlternativeName)
        ku = cert.extensions.get_extension_for_class(x509.KeyUsage).value
        assert ku.digital_signature and not ku.key_cert_sign


def test_the_router_certificate_alone_is_a_server_naming_the_addresses(tmp_path) -> None:
    from cryptography import x509
    from cryptography.x509.oid import ExtendedKeyUsageOID

    from services.cli.certs import make_certs

    make_certs(tmp_path, names=[ROUTER, TOOL], sans=["10.1.2.3", "edge.local"])
    router = _load(tmp_path / "router.pem")
    assert _eku(router) == [ExtendedKeyUsageOID.SERVER_AUTH]
    san = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert set(san.get_values_for_type(x509.DNSName)) == {"localhost", "edge.local"}
    assert {str(a) for a in san.get_values_for_type(x509.IPAddress)} == {"127.0.0.1", "10.1.2.3"}


def test_brian_certs_makes_the_operator_certificate_by_default(tmp_path) -> None:
    from services.cli.certs import DEFAULT_NAMES, make_certs

    assert OPERATOR in DEFAULT_NAMES and TOOL in DEFAULT_NAMES and ROUTER in DEFAULT_NAMES
    make_certs(tmp_path)
    assert _load(tmp_path / "operator.pem").subject.rfc4514_string() == "CN=operator"


def test_listeners_named_explicitly_get_server_usage_too(tmp_path) -> None:
    # The mesh layout with protocol tls: every service listens, so its certificate must serve.
    from cryptography import x509
    from cryptography.x509.oid import ExtendedKeyUsageOID

    from services.cli.certs import make_certs

    make_certs(tmp_path, names=["vision", TOOL], listeners=["vision"])
    vision = _load(tmp_path / "vision.pem")
    assert set(_eku(vision)) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
    vision.extensions.get_extension_for_class(x509.SubjectAlternativeName)
    assert _eku(_load(tmp_path / "tool.pem")) == [ExtendedKeyUsageOID.CLIENT_AUTH]


def test_a_listener_must_be_among_the_names(tmp_path) -> None:
    from services.cli.certs import make_certs

    with pytest.raises(ValueError, match="listener"):
        make_certs(tmp_path / "c", names=["vision"], listeners=["speech"])
    assert not (tmp_path / "c").exists()


def test_brian_certs_listeners_option(tmp_path) -> None:
    from cryptography.x509.oid import ExtendedKeyUsageOID
    from typer.testing import CliRunner

    from services.cli.main import app

    runner = CliRunner()
    ok = runner.invoke(app, ["certs", str(tmp_path / "a"), "--names", "vision,tool", "--listeners", "vision"])
    assert ok.exit_code == 0, ok.output
    assert ExtendedKeyUsageOID.SERVER_AUTH in _eku(_load(tmp_path / "a" / "vision.pem"))
    assert _eku(_load(tmp_path / "a" / "tool.pem")) == [ExtendedKeyUsageOID.CLIENT_AUTH]
    bad = runner.invoke(app, ["certs", str(tmp_path / "b"), "--names", "vision", "--listeners", "speech"])
    assert bad.exit_code == 2 and "listener" in bad.output
    assert not (tmp_path / "b").exists()
