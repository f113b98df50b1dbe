"""``brian certs``: a CA and one certificate per service, host and tool, for mutual TLS.

Made with the ``cryptography`` package (EC P-256 keys, PKCS#8 PEM). Every certificate's common
name is the process's name (``vision`` ... ``sim``, ``router``, ``tool``, ``operator``): the
router's access control (common/security.py) tells the roles apart by it.

Only a *listener* can act as a TLS server: its certificate has the ``serverAuth`` usage and the
subject alternative names clients check (``localhost``, ``127.0.0.1`` and the ``--san`` you
give). The router is the one listener by default, and its certificate is server-only. Every
other certificate is ``clientAuth`` only and names no host, so a client refuses it as a server:
``tool.pem`` (on both hosts) or a service's certificate cannot pose as the router. The mesh
layout with ``protocol: tls`` has every service listen: name them with ``listeners`` (``brian
certs --listeners``) and they are made for both uses.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
from collections.abc import Iterable
from pathlib import Path

from common.security import ROLES, ROUTER

DEFAULT_NAMES = (*ROLES, ROUTER)
"""Every role's certificate (each service, ``tool``, ``operator``) and the router's."""
MAX_DAYS = 36500
"""Longest validity ``brian certs`` makes (100 years; X.509 dates end in 9999)."""

# The name is both a file name in the output folder and the certificate's common name (at most
# 64 characters), so no path separators, dots or empty names.
_CERT_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
_HOST_NAME = re.compile(r"^(?=.{1,253}$)([A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*\.?$")


def check_names(names: Iterable[str]) -> list[str]:
    """The certificate names, each checked to be a plain identifier (``vision``, ``tool-2``).

    Raises:
        ValueError: A name is empty, not file-name safe, or ``ca`` (the CA's own files).
    """
    checked = list(names)
    if not checked:
        raise ValueError("no certificate names given")
    for name in checked:
        if not _CERT_NAME.match(name):
            raise ValueError(f"certificate name {name!r} must be letters, digits, '_' and '-' "
                             f"(1 to 64, starting with a letter or digit)")
        if name.lower() == "ca":
            raise ValueError("certificate name 'ca' is the CA's own (ca.pem, ca.key)")
    return checked


def check_days(days: int) -> int:
    """``days`` of validity, checked to be 1 to :data:`MAX_DAYS` (0 would be expired at once)."""
    if not 1 <= days <= MAX_DAYS:
        raise ValueError(f"days must be 1 to {MAX_DAYS}, not {days}")
    return days


def _san(names: Iterable[str]):
    from cryptography import x509

    out = []
    for raw in names:
        n = raw.strip()  # "192.168.1.20, edge.local": a space would become part of the name
        if not n:
            raise ValueError("an empty host name among the subject alternative names")
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(n)))
            continue
        except ValueError:
            pass
        if not _HOST_NAME.match(n):
            raise ValueError(f"subject alternative name {n!r} is neither an IP address nor a host name "
                             f"(letters, digits, '-' and dots, like edge.local)")
        out.append(x509.DNSName(n))
    return x509.SubjectAlternativeName(out)


def _write_key(path: Path, key) -> None:
    from cryptography.hazmat.primitives import serialization

    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def make_certs(out: Path, names: Iterable[str] = DEFAULT_NAMES, sans: Iterable[str] = (),
               days: int = 825, ca_name: str = "brian-ca", listeners: Iterable[str] = ()) -> list[Path]:
    """Write ``ca.pem``/``ca.key`` (reused if present) and ``<name>.pem``/``<name>.key``; return the files.

    ``router`` (when among ``names``) and ``listeners`` get ``serverAuth`` and the subject
    alternative names (``localhost``, ``127.0.0.1``, ``sans``); the router's is server-only,
    other listeners' are for both uses; every other certificate is ``clientAuth`` only, with no
    subject alternative name.

    Raises:
        ValueError: A name, a listener, a subject alternative name or ``days`` is invalid (see
            :func:`check_names`, :func:`check_days`); checked before anything is written.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    names, days = check_names(names), check_days(days)
    servers = set(listeners)
    if servers - set(names):
        raise ValueError(f"listener(s) {sorted(servers - set(names))} are not among the certificates made")
    servers |= {ROUTER} & set(names)
    alt = _san(["localhost", "127.0.0.1", *sans])
    out.mkdir(parents=True, exist_ok=True)
    now = dt.datetime.now(dt.timezone.utc) - dt.timedelta(minutes=5)
    ca_pem, ca_key_path = out / "ca.pem", out / "ca.key"
    written: list[Path] = []
    if ca_pem.exists() and ca_key_path.exists():
        ca_cert = x509.load_pem_x509_certificate(ca_pem.read_bytes())
        ca_key = serialization.load_pem_private_key(ca_key_path.read_bytes(), None)
    else:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, ca_name)])
        ca_cert = (
            x509.CertificateBuilder().subject_name(ca_subject).issuer_name(ca_subject)
            .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now).not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False,
                                         encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256())
        )
        _write_key(ca_key_path, ca_key)
        ca_pem.write_bytes(ca_cert.public_bytes(serialization.Encoding.PEM))
        written += [ca_pem, ca_key_path]
    for name in names:
        key = ec.generate_private_key(ec.SECP256R1())
        if name == ROUTER:
            usage = [ExtendedKeyUsageOID.SERVER_AUTH]
        elif name in servers:
            usage = [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
        else:
            usage = [ExtendedKeyUsageOID.CLIENT_AUTH]
        builder = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            # Never past the CA's own end: a certificate outliving its CA fails to verify then.
            .not_valid_before(now).not_valid_after(min(now + dt.timedelta(days=days), ca_cert.not_valid_after_utc))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False,
                                         content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False,
                                         encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage(usage), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
                           critical=False)
        )
        if name in servers:
            builder = builder.add_extension(alt, critical=False)
        cert = builder.sign(ca_key, hashes.SHA256())
        _write_key(out / f"{name}.key", key)
        (out / f"{name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        written += [out / f"{name}.pem", out / f"{name}.key"]
    return written
