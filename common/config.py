"""Typed configuration: a profile YAML file, then ``BRIAN_*`` environment overrides.

A profile (``deploy/<name>.yaml``) has three sections, each a mapping::

    common:   {robot: brian1, time_scale: 1.0}
    network:  {host: 127.0.0.1, base_port: 7460}
    services: {vision: {backend: sim}, physio: {...}, ...}

and, in a multi-host profile, ``deploy: {services: [vision, ...]}`` (what this host runs;
``BRIAN_DEPLOY__SERVICES='["vision", "sim"]'`` overrides it).

A service's config class declares ``common``, ``network``, ``zenoh`` and one section named
after the service. Environment variables override the file with ``__`` between levels, for
example ``BRIAN_COMMON__TIME_SCALE=20`` or ``BRIAN_PHYSIO__SOURCE=replay``. ``${VAR:default}``
in the YAML file is replaced from the environment.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, PydanticBaseSettingsSource, SettingsConfigDict

from common.topics import SERVICES, check_robot

DEPLOY_DIR = Path(__file__).resolve().parent.parent / "deploy"
DEFAULT_PROFILE = "local"
ENV_PREFIX = "BRIAN_"
_ENV_REF = re.compile(r"\$\{([A-Z0-9_]+)(?::([^}]*))?\}")


def xdg_home(var: str, fallback: str) -> Path:
    """The XDG base directory in ``var`` (``XDG_DATA_HOME``, ``XDG_CACHE_HOME``), else ``~/fallback``.

    As the XDG spec says, an empty or relative value is ignored: it would otherwise put data
    under whatever directory the process happens to start in.
    """
    value = os.environ.get(var, "")
    return Path(value) if value and os.path.isabs(value) else Path.home() / fallback


class ConfigError(ValueError):
    """A configuration file that cannot be read or does not validate."""


class Section(BaseModel):
    """Base of every config section: unknown keys are an error (typos do not pass silently)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class CommonSettings(Section):
    """Settings every service shares.

    Attributes:
        robot: This robot's id; the key prefix ``brian/<robot>/``.
        time_scale: How many times faster than real time the simulated person and the robot's
            action durations run (1 = real time; the demo uses more). Every service honours it.
        log_level: Python logging level name.
        seed: Seed for every random choice a service makes (simulated backends, exploration).
        data_dir: Where services keep files they make (learned state, caches).
    """

    robot: str = "brian1"
    time_scale: float = Field(default=1.0, gt=0.0, le=1000.0)
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    seed: int = 0
    data_dir: Path = Field(default_factory=lambda: xdg_home("XDG_DATA_HOME", ".local/share") / "brian")

    @field_validator("robot")
    @classmethod
    def _robot_is_a_key_chunk(cls, v: str) -> str:
        return check_robot(v)


class ZenohSettings(Section):
    """One Zenoh session's settings.

    Attributes:
        mode: ``peer``, ``client`` or ``router``.
        listen: Endpoints to listen on (``tcp/127.0.0.1:7460``).
        connect: Endpoints to connect to.
        multicast_scouting: Multicast discovery; off unless asked for (it floods every interface).
        lease_ms: Link lease; a silently dead peer's liveliness goes after about this long.
        retry_max_ms: Longest wait between reconnection attempts to an endpoint that went away
            (Zenoh's default grows to 4 s; a restarted service should be found sooner).
        block_close_ms: How long a put on a reliable (BLOCK) stream may wait for room in a
            link's full send queue before Zenoh closes that link (Zenoh's default: 5 s). The
            queue fills only when a peer has stopped reading (a stalled or suspended process)
            with megabytes still to go; meanwhile the publishing service's loop waits, so this
            bounds how long one stalled peer can freeze it.
        extra: Further raw Zenoh config keys (``"transport/link/tls/root_ca_certificate": ...``).
    """

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(default_factory=list)
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    lease_ms: int = Field(default=3000, ge=500, le=60000)
    retry_max_ms: int = Field(default=1000, ge=100, le=60000)
    block_close_ms: int = Field(default=1000, ge=10, le=60000)
    extra: dict[str, Any] = Field(default_factory=dict)

    def to_zenoh(self) -> Any:
        """Build the ``zenoh.Config`` (imported here so config parsing needs no Zenoh)."""
        import zenoh

        cfg = zenoh.Config()
        # insert_json5 takes JSON5 text, so every value goes through json.dumps.
        cfg.insert_json5("mode", json.dumps(self.mode))
        cfg.insert_json5("listen/endpoints", json.dumps(self.listen))
        cfg.insert_json5("connect/endpoints", json.dumps(self.connect))
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        cfg.insert_json5("transport/link/tx/lease", json.dumps(self.lease_ms))
        # connect/retry must be set as a whole object (notes/zenoh.md section 2).
        retry = {"period_init_ms": min(200, self.retry_max_ms), "period_max_ms": self.retry_max_ms,
                 "period_increase_factor": 2}
        cfg.insert_json5("connect/retry", json.dumps(retry))
        cfg.insert_json5("transport/link/tx/queue/congestion_control/block/wait_before_close",
                         json.dumps(self.block_close_ms * 1000))  # microseconds
        for key, value in self.extra.items():
            cfg.insert_json5(key, json.dumps(value))
        return cfg

    def check_files(self) -> None:
        """Raise :class:`ConfigError` naming the first certificate or key file that cannot be
        read; call it before opening the session."""
        for key, value in self.extra.items():
            if key.startswith("transport/link/tls/") and key.endswith(("_certificate", "_private_key")):
                _readable(Path(str(value)), key)


def _readable(path: Path, what: str) -> None:
    """Raise :class:`ConfigError` naming ``path`` if it cannot be read (Zenoh's own error names
    neither the file nor which one: "No such file or directory (os error 2)")."""
    try:
        with open(path, "rb") as handle:
            handle.read(1)
    except OSError as exc:
        raise ConfigError(f"{what}: cannot read {path}: {exc.strerror} (make certificates with brian certs and "
                          "copy this host's files; see docs/deployment.md)") from None


class TlsSettings(Section):
    """TLS (mutual by default) for every Zenoh link; the files ``brian certs`` makes.

    ``cert`` and ``key`` may contain ``{name}``, replaced by the session's name (the service,
    ``router`` or ``tool``): each process presents its own certificate, whose common name is
    its name, which is what the router's access control checks.

    Attributes:
        ca: The CA certificate every side trusts.
        cert: This process's certificate (PEM).
        key: Its private key (PEM, PKCS#8).
        mtls: Both sides present certificates (a client without one cannot connect).
        verify_name: A connector checks the listener's certificate names its address.
    """

    ca: Path
    cert: str
    key: str
    mtls: bool = True
    verify_name: bool = True

    def files(self, name: str) -> tuple[Path, Path, Path]:
        """``(ca, cert, key)`` for the process called ``name``."""
        return self.ca, Path(self.cert.format(name=name)), Path(self.key.format(name=name))


class NetworkSettings(Section):
    """Where the processes meet: the ``mesh`` layout (one host) or the ``router`` layout.

    In the mesh layout every service is a peer listening on ``host:base_port + i`` (``i`` its
    index in :data:`common.topics.SERVICES`) and connecting to every other one, so no router is
    needed and no path depends on gossip. Tools (``brian echo``, ``brian status``) connect to all.

    In the router layout (robot + edge PC) ``brian router`` runs a Zenoh router listening on
    ``router_listen`` (default: ``router``), and every service and tool is a Zenoh *client* of
    the ``router`` endpoints (in Zenoh 1.10 a router does not broker between peers). Clients
    reconnect by themselves after the router or the link comes back.

    Attributes:
        host: Address every mesh endpoint binds to and connects to.
        base_port: Port of the first service; the others follow.
        protocol: Link protocol of the mesh (``tcp``; ``tls`` needs ``tls``).
        layout: ``mesh`` or ``router``.
        router: The router endpoints clients connect to (``tls/10.0.0.2:7447``).
        router_listen: Where ``brian router`` listens (default: ``router``).
        tls: Certificates; required when any endpoint is ``tls/``.
        access_control: The router enforces the ACL generated from the topic catalogue
            (needs mTLS: subjects are certificate common names).
        connect_timeout_ms: How long a client waits for the router at start before it exits
            (the supervisor or systemd restarts it; a blocked open would ignore SIGTERM).
    """

    host: str = "127.0.0.1"
    base_port: int = Field(default=7460, ge=1024, le=65000)
    protocol: Literal["tcp", "tls"] = "tcp"
    layout: Literal["mesh", "router"] = "mesh"
    router: list[str] = Field(default_factory=list)
    router_listen: list[str] = Field(default_factory=list)
    tls: TlsSettings | None = None
    access_control: bool = True
    connect_timeout_ms: int = Field(default=10000, ge=500, le=600000)

    @model_validator(mode="after")
    def _consistent(self) -> NetworkSettings:
        if self.layout == "router" and not self.router:
            raise ValueError("layout router needs network.router (the router endpoints, e.g. tls/EDGE:7447)")
        uses_tls = self.protocol == "tls" or any(e.startswith("tls/") for e in self.router + self.router_listen)
        if uses_tls and self.tls is None:
            raise ValueError("tls/ endpoints need network.tls (ca, cert, key: see brian certs)")
        return self

    def endpoint(self, service: str) -> str:
        """The listen endpoint of ``service``."""
        return f"{self.protocol}/{self.host}:{self.base_port + SERVICES.index(service)}"

    def _tls_extra(self, name: str) -> dict[str, Any]:
        from common.security import tls_keys

        return tls_keys(self.tls, name) if self.tls is not None else {}

    def for_service(self, service: str, lease_ms: int = 3000) -> ZenohSettings:
        """Settings for ``service``: a mesh peer (listen on its own endpoint, connect to all
        others), or in the router layout a client of the router."""
        if self.layout == "router":
            return self._client(service, lease_ms)
        others = [self.endpoint(s) for s in SERVICES if s != service]
        return ZenohSettings(mode="peer", listen=[self.endpoint(service)], connect=others, lease_ms=lease_ms,
                             extra=self._tls_extra(service))

    def for_tool(self, name: str = "tool") -> ZenohSettings:
        """Settings for a command-line tool: a peer that listens nowhere and connects to all
        (mesh), or a client of the router presenting the ``name`` certificate."""
        if self.layout == "router":
            return self._client(name, 3000)
        return ZenohSettings(mode="peer", listen=[], connect=[self.endpoint(s) for s in SERVICES],
                             extra=self._tls_extra(name))

    def _client(self, name: str, lease_ms: int) -> ZenohSettings:
        extra = {"connect/timeout_ms": self.connect_timeout_ms, **self._tls_extra(name)}
        return ZenohSettings(mode="client", connect=list(self.router), lease_ms=lease_ms, extra=extra)

    def for_router(self) -> ZenohSettings:
        """Settings of ``brian router``: router mode on ``router_listen``, with the generated
        access control when ``access_control`` is on and mTLS identifies the clients."""
        from common.security import acl_config

        extra = self._tls_extra("router")
        if self.access_control and self.tls is not None and self.tls.mtls:
            extra["access_control"] = acl_config()
        return ZenohSettings(mode="router", listen=list(self.router_listen or self.router), extra=extra)


class ServiceConfig(BaseSettings):
    """Base of every service's config: the shared sections plus the service's own.

    Attributes:
        common: Shared settings.
        network: Where the processes meet.
        zenoh: An explicit Zenoh session; when absent it is derived from ``network``.
    """

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX, env_nested_delimiter="__", extra="forbid", frozen=True
    )

    common: CommonSettings = Field(default_factory=CommonSettings)
    network: NetworkSettings = Field(default_factory=NetworkSettings)
    zenoh: ZenohSettings | None = None

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        # The environment overrides the profile file (which arrives as init kwargs).
        return (env_settings, init_settings)

    def zenoh_for(self, service: str) -> ZenohSettings:
        """The Zenoh settings ``service`` opens its session with."""
        return self.zenoh if self.zenoh is not None else self.network.for_service(service)

    def redacted(self) -> dict[str, Any]:
        """The effective config as plain data, with secrets (keys, passwords) masked."""
        data = self.model_dump(mode="json")
        return _redact(data)


def _redact(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {
            k: ("***" if any(w in str(k).lower() for w in ("password", "private_key", "secret")) else _redact(v))
            for k, v in obj.items()
        }
    if isinstance(obj, list):
        return [_redact(v) for v in obj]
    return obj


def _interpolate(text: str, env: dict[str, str]) -> str:
    def sub(m: re.Match[str]) -> str:
        name, default = m.group(1), m.group(2)
        if name in env:
            return env[name]
        if default is None:
            raise ConfigError(f"${{{name}}} is used in the config but not set in the environment")
        return default

    return _ENV_REF.sub(sub, text)


def profile_path(profile: str | None = None, path: str | Path | None = None) -> Path:
    """The YAML file to load: an explicit path, ``$BRIAN_CONFIG``, else ``deploy/<profile>.yaml``."""
    if path is None and not profile and os.environ.get(f"{ENV_PREFIX}CONFIG"):
        path = os.environ[f"{ENV_PREFIX}CONFIG"]
    if path is not None:
        return Path(path)
    name = profile or os.environ.get(f"{ENV_PREFIX}PROFILE") or DEFAULT_PROFILE
    return DEPLOY_DIR / f"{name}.yaml"


_SECTIONS = ("common", "network", "services", "deploy")


def read_profile(profile: str | None = None, path: str | Path | None = None) -> dict[str, Any]:
    """Read and interpolate a profile file into plain data.

    Raises:
        ConfigError: The file cannot be read, is not UTF-8 YAML, or a top-level section is
            unknown or not a mapping; the message names the file.
    """
    file = profile_path(profile, path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        known = ""
        if file.parent == DEPLOY_DIR and not file.exists():
            names = sorted(p.stem for p in DEPLOY_DIR.glob("*.yaml"))
            known = f" (profiles in {DEPLOY_DIR}: {', '.join(names) or 'none'})"
        raise ConfigError(f"cannot read config file {file}: {exc.strerror}{known}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {file} is not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    try:
        data = yaml.safe_load(_interpolate(text, dict(os.environ))) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"config file {file} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"config file {file} must hold a mapping at the top")
    # YAML keys need not be strings (``1: a``), and mixed types do not sort.
    unknown = sorted(str(k) for k in set(data) - set(_SECTIONS))
    if unknown:
        raise ConfigError(f"config file {file}: unknown top-level sections {unknown}")
    for name in _SECTIONS:
        if data.get(name) is not None and not isinstance(data[name], dict):
            raise ConfigError(f"config file {file}: section {name} must be a mapping (key: value), "
                              f"not {type(data[name]).__name__} {data[name]!r}")
    return data


class DeploySettings(Section):
    """What one host of a multi-host deployment runs: a profile's ``deploy`` section.

    Attributes:
        services: The services ``brian up`` (and ``brian doctor``) take for this host; empty: all.
    """

    services: list[str] = Field(default_factory=list)

    @field_validator("services")
    @classmethod
    def _known_services(cls, v: list[str]) -> list[str]:
        for name in v:
            if name not in SERVICES:
                raise ValueError(f"unknown service {name!r}; valid: {', '.join(SERVICES)}")
        return v


def _deploy_env(env: dict[str, str]) -> dict[str, Any]:
    """``BRIAN_DEPLOY__<KEY>`` overrides (names in any case, values JSON as for every list)."""
    out: dict[str, Any] = {}
    for key in DeploySettings.model_fields:
        name = f"{ENV_PREFIX}DEPLOY__{key.upper()}"
        value = next((v for k, v in env.items() if k.upper() == name), None)
        if value is None:
            continue
        try:
            parsed = json.loads(value)
        except ValueError:
            parsed = None
        if not isinstance(parsed, list):
            raise ConfigError(f"{name}={value!r} must be a JSON list, e.g. {name}='[\"vision\", \"sim\"]'")
        out[key] = parsed
    return out


def deploy_settings(profile: str | None = None, path: str | Path | None = None) -> DeploySettings:
    """The ``deploy`` section of a profile (defaults when it has none), then the environment
    (``BRIAN_DEPLOY__SERVICES='["vision", "sim"]'``; ``[]``: every service).

    Raises:
        ConfigError: The file is bad (see :func:`read_profile`), an override is not a JSON
            list, or the result does not validate; the message names the file or the variable.
    """
    data = read_profile(profile, path)
    overrides = _deploy_env(dict(os.environ))
    try:
        return DeploySettings.model_validate({**(data.get("deploy") or {}), **overrides})
    except ValidationError as exc:
        where = describe(exc, prefix="deploy")
        source = ", ".join(f"{ENV_PREFIX}DEPLOY__{k.upper()}" for k in overrides)
        raise ConfigError(f"config file {profile_path(profile, path)}"
                          + (f" with {source} from the environment" if source else "") + f": {where}") from None


C = TypeVar("C", bound=ServiceConfig)


def load_config(cls: type[C], service: str, profile: str | None = None, path: str | Path | None = None) -> C:
    """Load ``service``'s config of type ``cls`` from a profile, then the environment."""
    data = read_profile(profile, path)
    kwargs: dict[str, Any] = {k: data[k] for k in ("common", "network") if k in data}
    section = (data.get("services") or {}).get(service)
    if section is not None:
        kwargs[service] = section
    try:
        return cls(**kwargs)
    except ValidationError as exc:
        raise ConfigError(f"config for {service} ({profile_path(profile, path)}): {describe(exc)}") from None
    except ValueError as exc:
        raise ConfigError(f"config for {service} ({profile_path(profile, path)}): {exc}") from None


def describe(exc: ValidationError, prefix: str = "") -> str:
    """A validation error as ``field.path: problem (got value)``, one per field, on one line.

    ``prefix`` is put before every field path (the section the model was read from).
    """
    parts = []
    for err in exc.errors():
        where = ".".join(str(p) for p in ([prefix] if prefix else []) + list(err["loc"])) or "(top)"
        got = err.get("input")
        shown = "" if isinstance(got, (dict, list)) or got is None else f" (got {got!r})"
        parts.append(f"{where}: {err['msg']}{shown}")
    return "; ".join(parts)
