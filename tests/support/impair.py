"""A TCP impairment relay (there is no netem in this kernel): delay, jitter, loss, cut, stall.

    python -m tests.support.impair --listen 127.0.0.1:17447 --target 127.0.0.1:7447 \
        [--delay-ms 50] [--jitter-ms 20] [--loss 0.01] [--seed 1]

Run it inside the test's network namespace between a Zenoh client and its router. Every
accepted connection is relayed to the target in both directions, chunk by chunk:

* delay/jitter: each chunk is due ``delay ± jitter`` (uniform) after it was read, but never
  before the chunk ahead of it (a TCP stream is never reordered, so jitter shows up as
  bunching, as it does on a real path);
* loss: a "lost" chunk is delivered one retransmission timeout (``--rto-ms``, 200) late,
  holding the stream behind it (head-of-line blocking, which is what loss does to TCP);
* ``cut``: every relayed connection is closed and new ones are closed on accept until
  ``restore`` (a link down for longer than the sessions' lease);
* ``stall``: nothing is forwarded, everything is kept, until ``restore`` releases the
  backlog at once (an outage that TCP rides out by retransmitting).

Control: one command per line on stdin (``delay MS JITTER_MS``, ``loss P``, ``cut``,
``stall``, ``restore``, ``quit``); each is answered ``OK <command>`` on stdout, after
``READY`` once listening. The relay exits on ``quit``, on EOF of stdin or after
``--max-seconds`` (a bound, so a forgotten relay stops by itself).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import random
import sys
import time
from dataclasses import dataclass, field


@dataclass
class Impairment:
    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    rto_s: float = 0.2
    cut: bool = False
    stalled: bool = False
    restored: asyncio.Event = field(default_factory=asyncio.Event)
    rng: random.Random = field(default_factory=random.Random)
    connections: set = field(default_factory=set)

    def due(self, now: float, previous: float) -> float:
        jitter = self.rng.uniform(-self.jitter_s, self.jitter_s) if self.jitter_s else 0.0
        due = now + max(0.0, self.delay_s + jitter)
        if self.loss and self.rng.random() < self.loss:
            due += self.rto_s
        return max(due, previous)


async def _pump(
    reader: asyncio.StreamReader, writer: asyncio.StreamWriter, imp: Impairment
) -> None:
    queue: asyncio.Queue[tuple[float, bytes] | None] = asyncio.Queue()

    async def read() -> None:
        last_due = 0.0
        try:
            while data := await reader.read(65536):
                last_due = imp.due(time.monotonic(), last_due)
                queue.put_nowait((last_due, data))
        except (ConnectionError, OSError):
            pass
        queue.put_nowait(None)

    async def write() -> None:
        while (item := await queue.get()) is not None:
            due, data = item
            while imp.stalled:
                await imp.restored.wait()
            if (wait := due - time.monotonic()) > 0:
                await asyncio.sleep(wait)
            writer.write(data)
            await writer.drain()

    reading = asyncio.create_task(read())
    try:
        await write()
    except (ConnectionError, OSError):
        pass
    finally:
        reading.cancel()
        with contextlib.suppress(Exception):
            writer.close()


async def _relay(client_r, client_w, target: tuple[str, int], imp: Impairment) -> None:
    if imp.cut:
        client_w.close()
        return
    try:
        server_r, server_w = await asyncio.open_connection(*target)
    except OSError:
        client_w.close()
        return
    task = asyncio.current_task()
    imp.connections.add((task, client_w, server_w))
    try:
        await asyncio.gather(_pump(client_r, server_w, imp), _pump(server_r, client_w, imp))
    except asyncio.CancelledError:
        pass
    finally:
        imp.connections.discard((task, client_w, server_w))
        for w in (client_w, server_w):
            with contextlib.suppress(Exception):
                w.close()


def _apply(command: str, imp: Impairment) -> bool:
    words = command.split()
    if not words:
        return True
    verb = words[0]
    if verb == "delay":
        imp.delay_s = float(words[1]) / 1000
        imp.jitter_s = float(words[2]) / 1000 if len(words) > 2 else 0.0
    elif verb == "loss":
        imp.loss = float(words[1])
    elif verb == "cut":
        imp.cut = True
        for task, client_w, server_w in list(imp.connections):
            for w in (client_w, server_w):
                with contextlib.suppress(Exception):
                    w.transport.abort()  # RST, like a link that is gone
            task.cancel()
    elif verb == "stall":
        imp.stalled = True
        imp.restored.clear()
    elif verb == "restore":
        imp.cut = False
        imp.stalled = False
        imp.restored.set()
    elif verb == "quit":
        return False
    else:
        raise ValueError(f"unknown command {command!r}")
    return True


async def _main(args: argparse.Namespace) -> int:
    imp = Impairment(
        delay_s=args.delay_ms / 1000,
        jitter_s=args.jitter_ms / 1000,
        loss=args.loss,
        rto_s=args.rto_ms / 1000,
        rng=random.Random(args.seed),
    )
    host, port = args.listen.rsplit(":", 1)
    thost, tport = args.target.rsplit(":", 1)
    target = (thost, int(tport))
    server = await asyncio.start_server(
        lambda r, w: _relay(r, w, target, imp), host, int(port), reuse_address=True
    )
    print("READY", flush=True)
    loop = asyncio.get_running_loop()
    stdin = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(stdin), sys.stdin)
    deadline = time.monotonic() + args.max_seconds
    try:
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                line = await asyncio.wait_for(stdin.readline(), remaining)
            except TimeoutError:
                break
            if not line:
                break
            command = line.decode().strip()
            try:
                going_on = _apply(command, imp)
            except (ValueError, IndexError) as error:
                print(f"ERROR {error}", flush=True)
                continue
            print(f"OK {command}", flush=True)
            if not going_on:
                break
    finally:
        server.close()
        _apply("cut", imp)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--listen", required=True, metavar="HOST:PORT")
    parser.add_argument("--target", required=True, metavar="HOST:PORT")
    parser.add_argument("--delay-ms", type=float, default=0.0)
    parser.add_argument("--jitter-ms", type=float, default=0.0)
    parser.add_argument("--loss", type=float, default=0.0, help="chunk loss probability")
    parser.add_argument("--rto-ms", type=float, default=200.0, help="delay of a lost chunk")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-seconds", type=float, default=600.0)
    return asyncio.run(_main(parser.parse_args(argv)))


if __name__ == "__main__":
    sys.exit(main())
