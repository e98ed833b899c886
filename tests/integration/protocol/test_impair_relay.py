"""The impairment relay itself (tests/support/impair.py), over TCP in a private namespace:
it adds the delay it is told, keeps the stream in order under jitter, cuts and stalls."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.netns
ROOT = Path(__file__).resolve().parents[3]

PROBE = r"""
import json, socket, subprocess, sys, threading, time
srv = socket.create_server(("127.0.0.1", 7000))
def serve(c):
    while data := c.recv(65536):
        c.sendall(data)
def echo():
    while True:
        threading.Thread(target=serve, args=(srv.accept()[0],), daemon=True).start()
threading.Thread(target=echo, daemon=True).start()
relay = subprocess.Popen([sys.executable, "-m", "tests.support.impair",
    "--listen", "127.0.0.1:7001", "--target", "127.0.0.1:7000",
    "--delay-ms", "50", "--jitter-ms", "20", "--seed", "3"],
    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
assert relay.stdout.readline().strip() == "READY"
def command(text):
    relay.stdin.write(text + "\n"); relay.stdin.flush()
    assert relay.stdout.readline().strip() == "OK " + text
out = {}
c = socket.create_connection(("127.0.0.1", 7001)); c.settimeout(5)
rtts = []
for i in range(20):
    t = time.monotonic(); c.sendall(b"%04d" % i); assert c.recv(4) == b"%04d" % i
    rtts.append(time.monotonic() - t)
out["rtt_ms"] = sorted(1000 * r for r in rtts)
payload = b"".join(b"%05d" % i for i in range(2000))
for i in range(2000):
    c.sendall(b"%05d" % i)
got = b""
while len(got) < len(payload):
    got += c.recv(65536)
out["in_order"] = got == payload
command("stall")
t = time.monotonic(); c.sendall(b"held"); c.settimeout(0.5)
try:
    c.recv(4); out["stall_held"] = False
except socket.timeout:
    out["stall_held"] = True
command("restore"); c.settimeout(5)
out["after_stall"] = c.recv(4).decode()
command("cut")
c.settimeout(2)
try:
    out["cut_closed"] = c.recv(4) == b""
except (ConnectionResetError, socket.timeout) as e:
    out["cut_closed"] = isinstance(e, ConnectionResetError)
d = socket.create_connection(("127.0.0.1", 7001)); d.settimeout(2)
try:
    out["new_during_cut"] = d.recv(4) == b""
except ConnectionResetError:
    out["new_during_cut"] = True
command("restore")
e = socket.create_connection(("127.0.0.1", 7001)); e.settimeout(5)
e.sendall(b"back"); out["after_cut"] = e.recv(4).decode()
command("quit"); relay.wait(5)
print(json.dumps(out))
"""


def test_relay_delays_keeps_order_stalls_and_cuts(netns) -> None:
    result = netns.run(
        [sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    out = json.loads(result.stdout.strip().splitlines()[-1])
    rtt = out["rtt_ms"]
    median = rtt[len(rtt) // 2]
    print(f"\nrelay +50±20 ms each way: echo round trip median {median:.0f} ms")
    assert 2 * 50 - 2 * 20 <= median <= 2 * 50 + 2 * 20 + 30  # both directions delayed
    assert out["in_order"]  # jitter never reorders a TCP stream
    assert out["stall_held"] and out["after_stall"] == "held"  # kept, then released
    assert out["cut_closed"] and out["new_during_cut"]  # cut: closed, new ones refused
    assert out["after_cut"] == "back"
