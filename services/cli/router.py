"""``brian router``: a Zenoh router (zenoh-python in router mode) for the router layout.

No ``zenohd`` is packaged for this machine, and a Python session with ``mode: router`` routes
between clients (notes/zenoh.md). It listens on ``network.router_listen`` (default
``network.router``), with mTLS and the access control generated from the topic catalogue
(common/security.py) when the profile has ``network.tls``. It runs until SIGTERM or SIGINT.
"""

from __future__ import annotations

import logging
import signal
import threading

from common.config import ConfigError, ServiceConfig

log = logging.getLogger("brian.router")


def run_router(cfg: ServiceConfig, ready: threading.Event | None = None,
               stop: threading.Event | None = None) -> int:
    """Open the router session and hold it until ``stop`` (or a signal); return an exit code."""
    import zenoh

    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    settings = cfg.network.for_router()
    if not settings.listen:
        log.error("no router endpoint: set network.router (or router_listen) in the profile")
        return 2
    acl = "on" if "access_control" in settings.extra else "off"
    tls = "on" if cfg.network.tls is not None else "off"
    try:
        settings.check_files()
        session = zenoh.open(settings.to_zenoh())
    except ConfigError as exc:
        log.error("router: %s", exc)
        return 2
    except zenoh.ZError as exc:
        log.error("router could not start on %s: %s", ", ".join(settings.listen), exc)
        return 1
    with session:
        log.info("router %s listening on %s (tls %s, access control %s)", session.zid(),
                 ", ".join(settings.listen), tls, acl)
        if ready is not None:
            ready.set()
        while not stop.wait(1.0):
            pass
    log.info("router stopped")
    return 0
