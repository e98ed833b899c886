"""Checks of transport settings that need no socket, file or bus: a bad LCM URL or an
unknown python-can interface is refused when the configuration is validated (and by
``--check-config``), before anything is opened.

Each check raises ``ValueError`` with the reason; the caller names the key or flag.
"""

from __future__ import annotations

import ipaddress
from urllib.parse import parse_qsl, urlsplit

# LCM's providers and the URL options each one reads (liblcm 1.5: lcm.c, lcm_udpm.c,
# lcm_mpudpm.c, lcm_file.c, lcm_memq.c, lcm_tcpq.c). An option not listed here is
# ignored by liblcm with a warning on stderr; we refuse it instead.
LCM_PROVIDERS: dict[str, tuple[str, ...]] = {
    "udpm": ("ttl", "recv_buf_size", "transmit_only"),
    "mpudpm": ("ttl", "recv_buf_size", "nports"),
    "file": ("mode", "speed", "start_timestamp"),
    "memq": (),
    "tcpq": (),
}
LCM_FILE_MODES = ("r", "w", "a")


def _int_option(name: str, text: str, low: int, high: int) -> None:
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"option {name}={text!r} is not an integer") from None
    if not low <= value <= high:
        raise ValueError(f"option {name}={value} is outside {low}..{high}")


def _host_port(netloc: str, *, multicast: bool) -> None:
    host, sep, port = netloc.rpartition(":")
    if not sep or not host or not port:
        raise ValueError(f"expected ADDRESS:PORT, got {netloc!r}")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"port must be in 1..65535, got {port!r}")
    if multicast:
        try:
            address = ipaddress.IPv4Address(host)
        except ValueError:
            raise ValueError(f"{host!r} is not an IPv4 address") from None
        if not address.is_multicast:
            raise ValueError(f"{host} is not a multicast address (224.0.0.0/4)")


def check_lcm_url(url: str) -> None:
    """Raise ValueError unless ``url`` is an LCM URL liblcm can open (syntax only)."""
    if not url.isprintable() or any(ch.isspace() for ch in url):
        raise ValueError(f"{url!r} contains spaces or control characters")
    parts = urlsplit(url)
    provider = parts.scheme
    if "://" not in url or provider not in LCM_PROVIDERS:
        known = ", ".join(f"{p}://" for p in LCM_PROVIDERS)
        raise ValueError(f"{url!r}: unknown LCM provider (known: {known})")
    try:
        options = parse_qsl(parts.query, keep_blank_values=True, strict_parsing=bool(parts.query))
    except ValueError:
        raise ValueError(f"{url!r}: options must be ?key=value&key=value") from None
    allowed = LCM_PROVIDERS[provider]
    for name, value in options:
        if name not in allowed:
            raise ValueError(
                f"{url!r}: {provider}:// has no option {name!r} (known: {', '.join(allowed)})"
            )
        if name == "ttl":
            _int_option(name, value, 0, 255)
        elif name in ("recv_buf_size", "nports"):
            _int_option(name, value, 1, 2**31 - 1)
        elif name == "mode" and value not in LCM_FILE_MODES:
            raise ValueError(f"{url!r}: mode must be one of {', '.join(LCM_FILE_MODES)}")
    target = url.split("://", 1)[1].split("?", 1)[0]
    if provider in ("udpm", "mpudpm") and target:
        _host_port(target, multicast=True)
    elif provider == "tcpq" and target:
        _host_port(target, multicast=False)
    elif provider == "file" and not target:
        raise ValueError(f"{url!r}: file:// needs a path")


def check_can_interface(name: str) -> None:
    """Raise ValueError unless python-can knows the interface (plugins included)."""
    from can.interfaces import VALID_INTERFACES

    if name not in VALID_INTERFACES:
        raise ValueError(
            f"unknown python-can interface {name!r} (known: {', '.join(sorted(VALID_INTERFACES))})"
        )
