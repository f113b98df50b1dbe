"""Finding free loopback ports for a mesh of services."""

from __future__ import annotations

import random
import socket
from pathlib import Path

from common.topics import SERVICES


def _free(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def _ephemeral_start() -> int:
    """The first port the kernel hands out to outgoing connections (Linux; else IANA's 49152)."""
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 49152


def free_base_port(host: str = "127.0.0.1", count: int = len(SERVICES), rng: random.Random | None = None) -> int:
    """A base port such that ``count`` consecutive ports are free on ``host`` right now.

    Chosen below the ephemeral range: a port in it can be taken, between this check and the
    listener's bind, as the source port of any outgoing connection (Zenoh peers keep
    connecting and retrying), which made a test's service fail with "address already in use".
    """
    rng = rng or random.Random()
    top = min(60000, _ephemeral_start()) - count
    bottom = 20000 if top > 22000 else 10000
    for _ in range(200):
        base = rng.randrange(bottom, top)
        if all(_free(host, base + i) for i in range(count)):
            return base
    raise RuntimeError(f"no {count} consecutive free ports found on {host}")
