"""``brian doctor``: is this host's config sound, can it reach the others, who is alive where?

Checks, in order, each reported as ok / warn / fail with a sentence:

1. the profile loads and validates;
2. the TLS files exist, parse, are signed by the CA, are in date, carry the expected common
   name, each private key is the one of its certificate, and the router's certificate names
   the address clients dial;
3. every endpoint answers a TCP connect (with a timeout);
4. a Zenoh session opens with this host's settings (TLS errors are put in words);
5. which services are alive, on which host, and what each host should put in its connect list.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import socket
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from common.config import ConfigError, ServiceConfig, load_config
from common.security import ROUTER, TOOL
from common.topics import SERVICES


@dataclass
class Check:
    what: str
    result: str  # ok | warn | fail
    detail: str


def parse_endpoint(ep: str) -> tuple[str, str, int]:
    """``tls/10.0.0.2:7447`` -> ``("tls", "10.0.0.2", 7447)`` (IPv6 in brackets allowed)."""
    proto, _, rest = ep.partition("/")
    rest = rest.split("#")[0].split("?")[0]
    host, _, port = rest.rpartition(":")
    return proto, host.strip("[]"), int(port)


def tcp_reachable(host: str, port: int, timeout: float) -> str | None:
    """None if a TCP connect succeeds, else the reason in words."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return None
    except socket.timeout:
        return f"no answer from {host}:{port} within {timeout} s (host down, wrong address or a firewall)"
    except ConnectionRefusedError:
        return f"{host}:{port} refused the connection (nothing listens there: is the router/service running?)"
    except OSError as exc:
        return f"{host}:{port}: {exc.strerror or exc}"


def _cert_checks(cfg: ServiceConfig, names: list[str], dial_hosts: list[str]) -> list[Check]:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    tls = cfg.network.tls
    out: list[Check] = []
    if tls is None:
        return out
    try:
        ca = x509.load_pem_x509_certificate(Path(tls.ca).read_bytes())
    except (OSError, ValueError) as exc:
        return [Check("tls ca", "fail", f"cannot read the CA certificate {tls.ca}: {exc}")]
    now = dt.datetime.now(dt.timezone.utc)
    ca_end = ca.not_valid_after_utc
    if ca_end < now:
        out.append(Check("tls ca", "fail", f"the CA {tls.ca} expired on {ca_end:%Y-%m-%d}: every certificate it "
                                           "signed is refused (make a new CA and certificates with brian certs)"))
    else:
        out.append(Check("tls ca", "ok", f"{tls.ca}: valid until {ca_end:%Y-%m-%d}"))
    for name in names:
        _, cert_path, key_path = tls.files(name)
        try:
            cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
        except OSError:
            out.append(Check(f"tls {name}", "warn" if name in (ROUTER, TOOL) else "fail",
                             f"no certificate at {cert_path} (make one with brian certs; copy it to this host)"))
            continue
        except ValueError as exc:
            out.append(Check(f"tls {name}", "fail", f"{cert_path} is not a PEM certificate: {exc}"))
            continue
        problems = []
        key_problem = _key_problem(cert, key_path)
        if key_problem:
            problems.append(key_problem)
        try:
            cert.verify_directly_issued_by(ca)
        except (ValueError, TypeError, Exception):  # noqa: BLE001 - any failure means "not ours"
            problems.append(f"it is not signed by the CA in {tls.ca} (the other side will refuse it)")
        # A chain is valid only while its CA is: the earlier of the two ends is the one that counts.
        until = min(cert.not_valid_after_utc, ca_end)
        if cert.not_valid_after_utc < now:
            problems.append(f"it expired on {cert.not_valid_after_utc:%Y-%m-%d}")
        elif cert.not_valid_before_utc > now:
            problems.append("it is not valid yet (check this host's clock)")
        cns = [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)]
        if cns != [name]:
            problems.append(f"its common name is {cns} but access control expects {name!r}")
        if name == ROUTER:
            try:
                san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
                names_in = {str(v) for v in san.get_values_for_type(x509.DNSName)}
                names_in |= {str(v) for v in san.get_values_for_type(x509.IPAddress)}
            except x509.ExtensionNotFound:
                names_in = set()
            for h in dial_hosts:
                if h not in names_in and not _is_any(h):
                    problems.append(f"clients dial {h} but the certificate only names {sorted(names_in)} "
                                    f"(remake it with brian certs --san {h})")
        out.append(Check(f"tls {name}", "fail" if problems else "ok",
                         "; ".join(problems) or f"{cert_path}: CN={name}, valid until {until:%Y-%m-%d}"
                                                + (" (when the CA expires)" if until < cert.not_valid_after_utc else "")))
    return out


def _key_problem(cert: Any, key_path: Path) -> str | None:
    """None if ``key_path`` holds the private key of ``cert``, else what is wrong, in words."""
    from cryptography.hazmat.primitives import serialization

    try:
        data = key_path.read_bytes()
    except FileNotFoundError:
        return f"its key {key_path} is missing"
    except PermissionError:
        return (f"its key {key_path} cannot be read by this user (keys are private: run brian doctor as "
                f"the user the services run as, e.g. sudo -u brian)")
    except OSError as exc:
        return f"its key {key_path} cannot be read: {exc.strerror or exc}"
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except TypeError:
        return f"its key {key_path} is encrypted (Zenoh needs it unencrypted, as brian certs writes it)"
    except Exception as exc:  # noqa: BLE001 - cryptography raises several kinds
        return f"its key {key_path} is not a PEM private key ({str(exc).splitlines()[0] if str(exc) else exc})"
    spki = serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo
    if key.public_key().public_bytes(*spki) != cert.public_key().public_bytes(*spki):
        return (f"its key {key_path} does not match it (the key belongs to another certificate: copy the "
                f"{key_path.name} made with this {key_path.stem}.pem)")
    return None


def _is_any(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_unspecified
    except ValueError:
        return False


def _zenoh_words(exc: Exception, tls: bool) -> str:
    text = str(exc).split(" at /")[0]
    if tls and "Timeout" in text:
        return (f"{text}: the TCP port answers but the TLS handshake failed. Usually: this host's "
                "certificate is not signed by the router's CA, the router's certificate does not name "
                "the address dialled, or (mTLS) this host presents no certificate")
    if "Unable to connect" in text:
        return f"{text}: no router or service answered"
    return text


def diagnose(cfg: ServiceConfig, timeout: float = 2.0, services: list[str] | None = None) -> dict[str, Any]:
    """Run every check for a loaded config; return checks, alive services and connect lists."""
    import zenoh

    from common.bus import QueryError, ZenohBus
    from common.messages.system import StatusRequest
    from common.topics import liveliness_pattern, parse_liveliness_key, status_queryable

    net = cfg.network
    checks: list[Check] = [Check("config", "ok", f"layout {net.layout}, robot {cfg.common.robot}")]
    if net.layout == "router":
        endpoints = list(net.router)
        connect_lists = {"every host (services and tools)": list(net.router),
                         "the edge PC's router listens on": list(net.router_listen or net.router)}
    else:
        endpoints = [net.endpoint(s) for s in SERVICES]
        connect_lists = {s: [net.endpoint(o) for o in SERVICES if o != s] for s in SERVICES}
    dial_hosts = sorted({parse_endpoint(e)[1] for e in endpoints})
    names = [ROUTER, TOOL, *(services or [])] if net.layout == "router" else [TOOL, *(services or SERVICES)]
    checks += _cert_checks(cfg, names, dial_hosts)
    reachable = 0
    for ep in endpoints:
        proto, host, port = parse_endpoint(ep)
        why = tcp_reachable(host, port, timeout)
        reachable += why is None
        checks.append(Check(f"reach {ep}", "ok" if why is None else ("fail" if net.layout == "router" else "warn"),
                            why or "TCP connect ok"))
    alive: list[dict[str, Any]] = []
    if reachable:
        tool = net.for_tool()
        if tool.mode == "client":
            tool = tool.model_copy(update={"extra": {**tool.extra, "connect/timeout_ms": int(timeout * 1000)}})
        try:
            with ZenohBus("brian-doctor", tool) as bus:
                checks.append(Check("zenoh session", "ok", f"opened as {tool.mode}"
                                    + (" with TLS" if net.tls else "")))
                for key in bus.alive(liveliness_pattern(None), timeout=timeout):
                    parsed = parse_liveliness_key(key)
                    if not parsed:
                        continue
                    row: dict[str, Any] = {"robot": parsed[0], "service": parsed[1]}
                    try:
                        st = bus.query(status_queryable(parsed[1]), parsed[0], StatusRequest(), timeout=timeout)
                        row.update(host=st.host, pid=st.pid, state=st.state)
                    except QueryError as exc:
                        row.update(state=f"no status ({exc.code})")
                    alive.append(row)
        except ConfigError as exc:  # this host's certificate files (already reported above)
            checks.append(Check("zenoh session", "fail", str(exc)))
        except zenoh.ZError as exc:
            checks.append(Check("zenoh session", "fail", _zenoh_words(exc, net.tls is not None)))
    return {"checks": [asdict(c) for c in checks], "alive": alive, "connect": connect_lists}


def run_doctor(profile: str | None, config: Path | None, timeout: float = 2.0, as_json: bool = False,
               console: Any = None) -> int:
    """The ``brian doctor`` command; exit code 1 if any check failed, 2 if the config is bad."""
    from common.config import deploy_settings

    try:
        cfg = load_config(ServiceConfig, "tool", profile=profile, path=config)
        listed = deploy_settings(profile, config).services
    except ConfigError as exc:
        report = {"checks": [asdict(Check("config", "fail", str(exc)))], "alive": [], "connect": {}}
        print(json.dumps(report)) if as_json else console.print(f"[red]fail[/red] config: {exc}")
        return 2
    report = diagnose(cfg, timeout, services=listed or None)
    failed = any(c["result"] == "fail" for c in report["checks"])
    if as_json:
        print(json.dumps(report))
        return 1 if failed else 0
    colour = {"ok": "green", "warn": "yellow", "fail": "red"}
    for c in report["checks"]:
        console.print(f"[{colour[c['result']]}]{c['result']:4}[/] {c['what']}: {c['detail']}")
    console.print("alive:" if report["alive"] else "alive: none reachable")
    for r in report["alive"]:
        console.print(f"  {r['robot']}/{r['service']} on {r.get('host', '?')} (pid {r.get('pid', '?')}): {r['state']}")
    console.print("connect lists:")
    for who, eps in report["connect"].items():
        console.print(f"  {who}: {json.dumps(eps)}")
    return 1 if failed else 0
