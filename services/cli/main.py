"""The ``brian`` command: run, supervise, demo and inspect the services."""

from __future__ import annotations

import json
import logging
import signal
import sys
import time
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
from rich.table import Table

from common.config import ConfigError, ServiceConfig, load_config
from common.topics import SERVICES
from services.cli.certs import MAX_DAYS, check_names
from services.cli.options import ConfigOpt, ProfileOpt, RobotOpt, say_error, tool_bus

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Brian: a socially assistive robot on Zenoh.")
console = Console()
err = Console(stderr=True, soft_wrap=True)

def _add_service_tools() -> None:
    from services.actuation.cli import app as actuation_app
    from services.deliberation.cli import app as train_app
    from services.physio.cli import app as physio_app
    from services.speech.cli import app as speech_app
    from services.cli.operator import game_app, users_app
    from services.vision.cli import app as vision_app

    app.add_typer(vision_app, name="vision")
    app.add_typer(speech_app, name="speech")
    app.add_typer(physio_app, name="physio")
    app.add_typer(actuation_app, name="actuation")
    app.add_typer(train_app, name="train")
    app.add_typer(game_app, name="game")
    app.add_typer(users_app, name="users")


_add_service_tools()


def _cert_names(value: str | None) -> str | None:
    """Typer callback: every name in a comma-separated ``--names`` must be a valid certificate name."""
    try:
        if value is not None:
            check_names(value.split(","))
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    return value




def _env(profile: str | None, config: Path | None) -> dict[str, str]:
    env = {}
    if profile:
        env["BRIAN_PROFILE"] = profile
    if config:
        env["BRIAN_CONFIG"] = str(config.resolve())
    return env


def _profile_services(profile: str | None, config: Path | None) -> list[str]:
    """The services this host runs: the profile's ``deploy.services``, else all of them."""
    from common.config import deploy_settings

    try:
        listed = deploy_settings(profile, config).services
    except ConfigError as exc:
        say_error(err, str(exc))
        raise typer.Exit(2) from None
    return listed or list(SERVICES)


@app.command()
def run(
    service: Annotated[str, typer.Argument(help=f"One of: {', '.join(SERVICES)}")],
    profile: ProfileOpt = None,
    config: ConfigOpt = None,
) -> None:
    """Run one service in this process until SIGINT/SIGTERM."""
    from common.service import run_service
    from services.registry import service_class

    try:
        cls = service_class(service)
        code = run_service(cls, profile=profile, config_path=str(config) if config else None)
    except (KeyError, ConfigError) as exc:
        say_error(err, f"{exc.args[0] if isinstance(exc, KeyError) else exc}")
        raise typer.Exit(2) from None
    raise typer.Exit(code)


@app.command()
def up(
    profile: ProfileOpt = None,
    config: ConfigOpt = None,
    services: Annotated[Optional[str], typer.Option(help="Comma-separated subset (default: all)")] = None,
    log_dir: Annotated[Optional[Path], typer.Option(help="Write each service's log here")] = None,
    connect: Annotated[Optional[str], typer.Option(help="Router endpoint(s), comma-separated "
                                                        "(tls/EDGE:7447): router layout")] = None,
) -> None:
    """Start the services as supervised processes on this host; Ctrl-C stops them all."""
    from services.cli.supervisor import GaveUp, Supervisor

    names = services.split(",") if services else _profile_services(profile, config)
    unknown = [n for n in names if n not in SERVICES]
    if unknown:
        say_error(err, f"unknown services {unknown}; valid: {', '.join(SERVICES)}")
        raise typer.Exit(2)
    logging.basicConfig(level="INFO", format="%(asctime)s supervisor %(levelname)s %(message)s")
    env = _env(profile, config)
    if connect:
        env.update({"BRIAN_NETWORK__LAYOUT": "router", "BRIAN_NETWORK__ROUTER": json.dumps(connect.split(","))})
    sup = Supervisor(names, env=env, log_dir=log_dir)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: sup._stopping.set())
    sup.start()
    console.print(f"running {', '.join(names)}; Ctrl-C stops them")
    try:
        sup.wait()
    except GaveUp as exc:
        say_error(err, f"gave up on {', '.join(c.name for c in sup.children.values() if c.given_up)} "
                       f"after {sup.max_restarts} quick restarts; stopped the rest (see its log)")
        raise typer.Exit(exc.code) from None
    codes = sup.stop()
    console.print(f"stopped: {codes}")


@app.command()
def demo(
    profile: ProfileOpt = None,
    time_scale: Annotated[float, typer.Option(min=0.1, max=100.0, help="World seconds per wall second")] = 8.0,
    seed: Annotated[int, typer.Option(help="Seed of the deal, the simulated person and every service (the "
                                           "processes run in real time, so two games can part ways)")] = 0,
    person: Annotated[str, typer.Option(help="Simulated person profile")] = "default",
    timeout: Annotated[Optional[float], typer.Option(min=1.0, help="Give up after this many wall seconds "
                                                      "(default: 60 plus 1,000 world seconds of game)")] = None,
    log_dir: Annotated[Optional[Path], typer.Option(help="Keep the services' logs here")] = None,
) -> None:
    """Start everything, play one whole game with a simulated person, print the transcript, stop."""
    from services.cli.demo import DEMO_GAME_WORLD_S, run_demo

    limit = timeout if timeout is not None else 60.0 + DEMO_GAME_WORLD_S / time_scale
    code = run_demo(profile=profile, time_scale=time_scale, seed=seed, person=person, timeout=limit,
                    log_dir=log_dir, console=console)
    raise typer.Exit(code)


def _tool_config(profile: str | None, config: Path | None) -> ServiceConfig:
    try:
        return load_config(ServiceConfig, "tool", profile=profile, path=config)
    except ConfigError as exc:
        say_error(err, str(exc))
        raise typer.Exit(2) from None


@app.command()
def status(
    profile: ProfileOpt = None,
    config: ConfigOpt = None,
    robot: RobotOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON")] = False,
) -> None:
    """Which services are alive where, with their state and counters."""
    from common.bus import QueryError
    from common.messages.system import StatusRequest
    from common.topics import liveliness_pattern, parse_liveliness_key, status_queryable

    cfg = _tool_config(profile, config)
    with tool_bus("brian-status", cfg.network.for_tool(), cfg.network.layout, err) as bus:
        alive = [parse_liveliness_key(k) for k in bus.alive(liveliness_pattern(robot), timeout=2.0)]
        rows = []
        for r, s in sorted(p for p in alive if p):
            try:
                st = bus.query(status_queryable(s), r, StatusRequest(), timeout=2.0)
                rows.append({"robot": r, "service": s, "host": st.host, "pid": st.pid, "state": st.state,
                             "uptime_s": round(st.uptime_s, 1), "backends": st.backends, "notes": st.notes,
                             "rejected": st.counters.get("rejected", 0)})
            except QueryError as exc:
                rows.append({"robot": r, "service": s, "state": f"no status ({exc.code})"})
    if as_json:
        print(json.dumps(rows))
        return
    table = Table("robot", "service", "host", "pid", "state", "uptime s", "backends", "rejected", "notes")
    for row in rows:
        table.add_row(row["robot"], row["service"], str(row.get("host", "")), str(row.get("pid", "")), row["state"],
                      str(row.get("uptime_s", "")), json.dumps(row.get("backends", {})), str(row.get("rejected", "")),
                      "; ".join(row.get("notes", [])))
    console.print(table if rows else "no service is alive")


def _key_expr(expr: str) -> str:
    """``expr`` if Zenoh accepts it as a key expression, else exit 2 with Zenoh's reason."""
    import zenoh

    try:
        zenoh.KeyExpr(expr)
    except zenoh.ZError as exc:
        say_error(err, str(exc).split(' at /')[0])
        raise typer.Exit(2) from None
    return expr


@app.command()
def echo(
    key: Annotated[str, typer.Argument(help="A stream (vision/events), or a key expression (brian/**)")],
    profile: ProfileOpt = None,
    config: ConfigOpt = None,
    robot: RobotOpt = None,
    count: Annotated[int, typer.Option(min=0, help="Stop after this many messages (0: never)")] = 0,
    timeout: Annotated[float, typer.Option(min=0.0, help="Stop after this many seconds (0: never)")] = 0.0,
) -> None:
    """Print decoded messages live, one JSON line each (like ``ros2 topic echo``)."""
    from common.bus import Inbox
    from common.messages.base import DecodeError, decode

    cfg = _tool_config(profile, config)
    rb = robot or cfg.common.robot
    expr = _key_expr(key if key.startswith("brian/") else f"brian/{rb}/{key}")
    inbox = Inbox()
    seen = 0
    deadline = time.monotonic() + timeout if timeout else None
    with tool_bus("brian-echo", cfg.network.for_tool(), cfg.network.layout, err) as bus:
        bus.subscribe_raw(expr, inbox)
        try:
            while count == 0 or seen < count:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                item = inbox.get(timeout=0.5 if left is None else min(0.5, left))
                if item is None:
                    continue
                seen += 1
                try:
                    env, msg = decode(item.payload)
                    line = {"key": item.key, "kind": env.kind, "v": env.v, "src": env.src, "seq": env.seq,
                            "ts_ns": env.ts_ns, "data": msg.model_dump(mode="json")}
                except DecodeError as exc:
                    line = {"key": item.key, "error": str(exc)}
                print(json.dumps(line), flush=True)
        except KeyboardInterrupt:
            pass


@app.command()
def router(profile: ProfileOpt = None, config: ConfigOpt = None,
           listen: Annotated[Optional[str], typer.Option(help="Endpoint(s) to listen on, comma-separated")] = None) -> None:
    """Run the Zenoh router of the router layout (edge PC) until SIGTERM."""
    from services.cli.router import run_router

    cfg = _tool_config(profile, config)
    if listen:
        cfg = cfg.model_copy(update={"network": cfg.network.model_copy(update={"router_listen": listen.split(",")})})
    logging.basicConfig(level=cfg.common.log_level, format="%(asctime)s router %(levelname)s %(message)s")
    raise typer.Exit(run_router(cfg))


@app.command()
def certs(out_dir: Annotated[Path, typer.Argument(help="Folder for ca.pem and <name>.pem/.key")],
          san: Annotated[Optional[str], typer.Option(help="Extra host names/IPs the router is reached at, comma-separated")] = None,
          names: Annotated[Optional[str], typer.Option(help="Certificates to make, comma-separated (default: every "
                                                            "service, router, tool, operator)",
                                                       callback=_cert_names)] = None,
          days: Annotated[int, typer.Option(min=1, max=MAX_DAYS, help="Validity in days")] = 825,
          listeners: Annotated[Optional[str], typer.Option(help="Certificates that may also serve TLS, comma-separated "
                                                                "(only the mesh layout with protocol tls needs any; "
                                                                "the router's always does)")] = None) -> None:
    """Make a CA and one mTLS certificate per service, the router, tool and operator (CN = name).

    Only the router's certificate (and --listeners) can act as a TLS server; the others are client-only.
    """
    from services.cli.certs import DEFAULT_NAMES, make_certs

    try:
        files = make_certs(out_dir, names.split(",") if names else DEFAULT_NAMES, san.split(",") if san else (), days,
                           listeners=listeners.split(",") if listeners else ())
    except ValueError as exc:
        say_error(err, str(exc))
        raise typer.Exit(2) from None
    except OSError as exc:
        say_error(err, f"cannot write certificates to {out_dir}: {exc.strerror}")
        raise typer.Exit(2) from None
    console.print(f"wrote {len(files)} files to {out_dir} (keep *.key private; copy ca.pem and each host's own pair)")


@app.command()
def doctor(profile: ProfileOpt = None, config: ConfigOpt = None,
           timeout: Annotated[float, typer.Option(help="Seconds per reachability check")] = 2.0,
           as_json: Annotated[bool, typer.Option("--json", help="Print JSON")] = False) -> None:
    """Check the config, the certificates and every endpoint; say what is alive where."""
    from services.cli.doctor import run_doctor

    raise typer.Exit(run_doctor(profile, config, timeout=timeout, as_json=as_json, console=console))


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    sys.exit(app())
