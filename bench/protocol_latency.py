"""Publish -> receive latency between two processes, over LCM udpm, CAN udp_multicast and
Zenoh (peer to peer and through one gesture-router, TCP and mutual TLS), inside a private
network namespace (needs root).

    .venv/bin/python bench/protocol_latency.py [--rounds N] [--interval S] [--only zenoh]

A `ping` process publishes BaseVelocity; an `echo` process answers each with a Gripper;
the ping side times the round trip. One-way latency = RTT / 2 (median and p99). CPU per
message: ping and echo CPU time over the timed rounds / (2 x rounds) messages, each one
published and received (the router's own CPU per routed message beside it). Every message
is signed and checked (protocol version 2; the MAC runs with or without a key). On LCM and
CAN a second run puts the BaseVelocity first in a daemon-like cycle (base, arm, hand,
mode): on CAN the authenticator frame closes the cycle, so the difference is the latency
the per-cycle authentication adds.
Targets: median one-way < 1 ms; through one router <= 1 ms median added over LCM; the
added command latency of the cycle < 1 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TOOL = [sys.executable, "-m", "gesture_teleop.tools.roundtrip"]
ROUTER_PORT = 7447
PEER_PORT = 7450


def zenoh_client(endpoint: str) -> list[str]:
    return ["--transport", "zenoh", "--zenoh-mode", "client", "--zenoh-connect", endpoint]


def tls_files(folder: Path) -> dict[str, Path]:
    subprocess.run(
        [str(ROOT / "deploy/tls/make-certs.sh"), str(folder), "localhost", "ping", "echo"],
        check=True,
        capture_output=True,
    )

    def member(name: str, mode: str, endpoint: str, listen: bool = False) -> Path:
        tls = {
            "root_ca_certificate": str(folder / "ca.pem"),
            "enable_mtls": True,
            "verify_name_on_connect": True,
            "connect_certificate": str(folder / f"{name}.pem"),
            "connect_private_key": str(folder / f"{name}-key.pem"),
        }
        config = {
            "mode": mode,
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"link": {"tls": tls}, "shared_memory": {"enabled": False}},
        }
        if listen:  # a TLS peer that accepts: the router certificate (SAN localhost)
            tls["listen_certificate"] = str(folder / "router.pem")
            tls["listen_private_key"] = str(folder / "router-key.pem")
            config["listen"] = {"endpoints": [endpoint]}
        else:
            config["connect"] = {"endpoints": [endpoint]}
        path = folder / f"{name}-{mode}-{'listen' if listen else 'connect'}.json5"
        path.write_text(json.dumps(config))
        return path

    text = (ROOT / "deploy/tls/router.json5").read_text()  # the shipped one, pointed here
    text = text.replace("/run/credentials/gesture-router.service/", f"{folder}/")
    text = text.replace("/etc/gesture-teleop/tls/", f"{folder}/")
    text = text.replace("tls/[::]:7447", f"tls/127.0.0.1:{ROUTER_PORT}")
    (folder / "router.json5").write_text(text)
    peer = f"tls/localhost:{PEER_PORT}"
    routed = f"tls/localhost:{ROUTER_PORT}"
    return {
        "router": folder / "router.json5",
        "peer_echo": member("echo", "peer", f"tls/127.0.0.1:{PEER_PORT}", listen=True),
        "peer_ping": member("ping", "peer", peer),
        "client_echo": member("echo", "client", routed),
        "client_ping": member("ping", "client", routed),
    }


def cases(tls: dict[str, Path]) -> list[tuple[str, list[str], list[str], list[str] | None]]:
    """(label, echo flags, ping flags, router argv or None)."""
    lcm = ["--transport", "lcm", "--lcm-url", "udpm://239.255.76.67:7667?ttl=0"]
    can = ["--transport", "can", "--can-interface", "udp_multicast"]
    tcp_router = f"tcp/127.0.0.1:{ROUTER_PORT}"
    router = [str(BIN / "gesture-router"), "--listen", tcp_router]
    tls_router = [str(BIN / "gesture-router"), "--config", str(tls["router"])]
    return [
        ("LCM udpm", lcm, lcm, None),
        ("CAN udp_multicast", can, can, None),
        (
            "Zenoh peer TCP",
            ["--transport", "zenoh", "--zenoh-listen", f"tcp/127.0.0.1:{PEER_PORT}"],
            ["--transport", "zenoh", "--zenoh-connect", f"tcp/127.0.0.1:{PEER_PORT}"],
            None,
        ),
        (
            "Zenoh peer TLS",
            ["--transport", "zenoh", "--zenoh-config", str(tls["peer_echo"])],
            ["--transport", "zenoh", "--zenoh-config", str(tls["peer_ping"])],
            None,
        ),
        ("Zenoh router TCP", zenoh_client(tcp_router), zenoh_client(tcp_router), router),
        (
            "Zenoh router TLS",
            ["--transport", "zenoh", "--zenoh-config", str(tls["client_echo"])],
            ["--transport", "zenoh", "--zenoh-config", str(tls["client_ping"])],
            tls_router,
        ),
    ]


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_case(
    ns: str, label: str, echo_flags, ping_flags, router_argv, args, cycle: bool = False
) -> dict:
    wrap = ["ip", "netns", "exec", ns]
    router = None
    if router_argv:
        router = subprocess.Popen([*wrap, *router_argv], stderr=subprocess.PIPE, text=True)
        while "listening on" not in (router.stderr.readline() or "listening on"):
            pass
    echo = subprocess.Popen(
        [*wrap, *TOOL, "echo", "--timeout", "600", *echo_flags],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert echo.stdout.readline().strip() == "READY"
        time.sleep(0.5)
        router_cpu0 = cpu_s(router.pid) if router else 0.0
        ping = ["ping", "--rounds", str(args.rounds), "--interval", str(args.interval)]
        ping += ["--cycle"] if cycle else []
        out = subprocess.run(
            [*wrap, *TOOL, *ping, "--warmup", "20", *ping_flags],
            check=True,
            capture_output=True,
            text=True,
            cwd=ROOT,
        ).stdout
        router_cpu = cpu_s(router.pid) - router_cpu0 if router else None
    finally:
        echo.terminate()
        echo_out = echo.communicate(timeout=10)[0]
        if router:
            router.terminate()
            router.wait(timeout=10)
    r = json.loads(out.strip().splitlines()[-1])
    echo_summary = json.loads(echo_out.strip().splitlines()[-1]) if echo_out.strip() else {}
    messages = 2 * r["rounds"]
    r["label"] = label
    # both processes' CPU over the timed rounds (echo's also covers the warm-up: a bound)
    r["cpu_us_per_msg"] = 1e6 * (r["cpu_s"] + echo_summary.get("cpu_s", 0.0)) / messages
    r["router_cpu_us_per_msg"] = None if router_cpu is None else 1e6 * router_cpu / messages
    return r


def ip(*argv: str) -> None:
    subprocess.run(["ip", *argv], check=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2000)
    parser.add_argument("--interval", type=float, default=0.002, help="s between pings")
    parser.add_argument("--only", default="", help="run the cases whose label contains this")
    args = parser.parse_args()
    if os.geteuid() != 0:
        print("SKIPPED: needs root (the benchmark runs inside a private network namespace)")
        return 0
    print(f"load before: {Path('/proc/loadavg').read_text().strip()}")
    ns = f"gt-bench-{uuid.uuid4().hex[:8]}"
    ip("netns", "add", ns)
    results = []
    try:
        ip("-n", ns, "link", "set", "lo", "up")
        ip("-n", ns, "link", "set", "lo", "multicast", "on")
        ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "lo")
        with tempfile.TemporaryDirectory() as tmp:
            for label, echo_flags, ping_flags, router in cases(tls_files(Path(tmp))):
                if args.only.lower() not in label.lower():
                    continue
                r = run_case(ns, label, echo_flags, ping_flags, router, args)
                results.append(r)
                routed = r["router_cpu_us_per_msg"]
                print(
                    f"{label:<18} rounds {r['rounds']}, lost {r['lost']}: one-way median "
                    f"{r['one_way_median_us']:.0f} us, p99 {r['one_way_p99_us']:.0f} us; CPU "
                    f"{r['cpu_us_per_msg']:.0f} us/msg (ends)"
                    + (f" + {routed:.0f} us/msg (router)" if routed is not None else ""),
                    flush=True,
                )
                if router is None and not label.startswith("Zenoh"):
                    c = run_case(ns, label, echo_flags, ping_flags, None, args, cycle=True)
                    added = c["one_way_median_us"] - r["one_way_median_us"]
                    verdict = "met" if added < 1000 else "MISSED"
                    print(
                        f"{label:<18} base in a 4-message cycle: one-way median "
                        f"{c['one_way_median_us']:.0f} us, lost {c['lost']}; the cycle adds "
                        f"{added:.0f} us (target < 1000 us: {verdict})",
                        flush=True,
                    )
    finally:
        subprocess.run(["ip", "netns", "delete", ns], capture_output=True)
    by_label = {r["label"]: r for r in results}
    lcm = by_label.get("LCM udpm")
    for label in ("Zenoh router TCP", "Zenoh router TLS"):
        if lcm and label in by_label:
            added = by_label[label]["one_way_median_us"] - lcm["one_way_median_us"]
            verdict = "met" if added <= 1000 else "MISSED"
            print(
                f"{label}: {added:+.0f} us median one-way over LCM (target <= 1000 us: {verdict})"
            )
    print(f"load after: {Path('/proc/loadavg').read_text().strip()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
