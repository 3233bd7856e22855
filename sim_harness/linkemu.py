"""A link emulator in user space: a proxy between a zenoh session and its router that delays,
jitters, loses, rate-limits and cuts what goes through it (no kernel module, loopback only).

    python -m sim_harness.linkemu --link "delay=100ms,jitter=50ms,loss=20%" \\
        --udp 127.0.0.1:7001=127.0.0.1:7447 --tcp 127.0.0.1:7002=127.0.0.1:7447

A session connects to the emulator's ports instead of the router's; the emulator opens its own
connection to the router for each client and shapes both directions, each on its own.

- Datagrams (UDP) are dropped with probability `loss` (independently), and each is delivered
  `delay` +- `jitter` (uniform) after it came in. Delivery is first-in first-out, as on one radio
  link whose delay varies with its queue and retries: a datagram is never delivered before one that
  came in ahead of it (its time is the later of its own and the one before).
- With `--zenoh-udp` the datagrams are a zenoh session's (a client on a `udp/` endpoint): one that
  begins with a best-effort frame (a state) is lost as above, and the reliable rest (declarations,
  queries, commands, telemetry, keep-alives) is shaped as on a stream, never lost but one `rto` late,
  each kind first-in first-out on its own. That is the link pair of a boat whose reliable traffic
  rides TCP and whose states ride UDP: zenoh has no retransmission of its own on a UDP link.
- A byte stream (TCP) cannot lose bytes without breaking the stream, so it is delayed and jittered
  the same way (first-in first-out, in chunks as they arrive), and `loss` there is what TCP makes of
  a lost segment: the chunk (and, first-in first-out, everything behind it) comes one retransmission
  timeout `rto` (default 200 ms) later. A zenoh client on a `tcp/` endpoint carries all its traffic
  on this link, so there its states are held up, never lost.
- `rate` limits the bytes a second each way: a chunk waits for the link to be free, and a datagram
  that would wait longer than `queue` is dropped (tail drop).
- A partition drops every datagram and holds every byte and every reliable zenoh datagram (a TCP
  sender's data waits, as behind a cut radio); a heal lets them go again. Partitions come from the
  schedule (`cut=10s+5s`: at 10 s after the start, for 5 s) or from signals: SIGUSR1 cuts, SIGUSR2
  heals (scenario events).

The emulator prints `ready` on stdout once it listens, and ends on SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import contextlib
import random
import signal
import socket
import sys
import threading
import time
from typing import cast

from sim_harness.linkspec import LinkSpec, parse_link
from swarm.runtime.processes import watch_lifeline
from vessel.errors import InputError


class Shaper:
    """One direction of a link: when a chunk of `size` bytes that came in at `now` goes out, or
    None when it is lost. `cut` is the partition in force (set by the schedule or a signal)."""

    def __init__(self, spec: LinkSpec, rng: random.Random, lossy: bool) -> None:
        self.spec, self.rng, self.lossy = spec, rng, lossy
        self.cut = False
        self._link_free = 0.0
        self._last_due = 0.0

    def admit(self, now: float, size: int) -> float | None:
        s = self.spec
        lost = s.loss > 0.0 and self.rng.random() < s.loss
        if self.lossy and (self.cut or lost):
            return None
        start = now + (s.rto_s if lost else 0.0)  # a stream: the segment is sent again
        if s.rate_bps > 0.0:
            start = max(now, self._link_free)
            if self.lossy and start - now > s.queue_s:
                return None
            self._link_free = start + size * 8.0 / s.rate_bps
            start = self._link_free
        due = max(self._last_due, start + s.delay_s + self.rng.uniform(-s.jitter_s, s.jitter_s))
        self._last_due = due
        return due


FRAME, FRAGMENT, RELIABLE_FLAG = 0x05, 0x06, 0x20  # zenoh 1.x transport message ids and the R flag


def best_effort(datagram: bytes) -> bool:
    """Whether a zenoh datagram begins with a best-effort frame or fragment (a state), so that the
    link may lose it; anything else (reliable frames, keep-alives, the handshake) it must deliver."""
    return bool(datagram) and datagram[0] & 0x1F in (FRAME, FRAGMENT) and not datagram[0] & RELIABLE_FLAG


class _Pipe:
    """A first-in first-out queue of chunks, each sent by `send` at its due time (a timer on the
    loop for the head); while `shaper.cut` (on a stream) the head waits for the heal."""

    def __init__(self, shaper: Shaper, send: collections.abc.Callable[[bytes], None], emulator: Emulator) -> None:
        self.shaper, self.send, self.emulator = shaper, send, emulator
        self.queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self.loop = asyncio.get_running_loop()
        self.timer: asyncio.TimerHandle | None = None

    def put(self, data: bytes) -> None:
        due = self.shaper.admit(time.monotonic(), len(data))
        if due is None:
            self.emulator.dropped += 1
            return
        self.queue.append((due, data))
        if len(self.queue) == 1:
            self.flush()

    def flush(self) -> None:
        """Send every chunk that is due (none while cut); wake again for the next one."""
        if self.timer is not None:
            self.timer.cancel()
            self.timer = None
        if self.shaper.cut:
            return
        now = time.monotonic()
        while self.queue and self.queue[0][0] <= now:
            self.emulator.forwarded += 1
            self.send(self.queue.popleft()[1])
        if self.queue:  # loop.time() is monotonic, the clock of the due times
            self.timer = self.loop.call_at(self.loop.time() + self.queue[0][0] - now, self.flush)

    def close(self) -> None:
        if self.timer is not None:
            self.timer.cancel()


class Emulator:
    """The proxies of one link, each direction shaped by its own `Shaper`."""

    def __init__(self, spec: LinkSpec, seed: int = 0, epoch_wall: float | None = None,
                 zenoh_udp: bool = False) -> None:
        self.spec = spec
        self.zenoh_udp = zenoh_udp  # datagrams are zenoh's: only best-effort frames are lost
        self.rng = random.Random(seed)
        self.pipes: list[_Pipe] = []
        self.forwarded = 0
        self.dropped = 0
        self._cut = False
        self.started = time.monotonic()  # partitions count from here, or from the run's t = 0
        if epoch_wall is not None:
            self.started += epoch_wall - time.time()

    def shaper(self, lossy: bool) -> Shaper:
        shaper = Shaper(self.spec, self.rng, lossy)
        shaper.cut = self._cut
        return shaper

    def set_cut(self, cut: bool) -> None:
        """Cut (True) or heal (False) every direction of the link."""
        self._cut = cut
        for pipe in self.pipes:
            pipe.shaper.cut = cut
            pipe.flush()

    async def schedule(self) -> None:
        for at, duration in sorted(self.spec.partitions):
            await asyncio.sleep(max(0.0, self.started + at - time.monotonic()))
            self.set_cut(True)
            await asyncio.sleep(duration)
            self.set_cut(False)

    async def tcp(self, listen: tuple[str, int], upstream: tuple[str, int]) -> asyncio.Server:
        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            try:
                up_reader, up_writer = await asyncio.open_connection(*upstream)
            except OSError:
                writer.close()
                return
            pipes = [_Pipe(self.shaper(False), up_writer.write, self), _Pipe(self.shaper(False), writer.write, self)]
            self.pipes += pipes

            async def pump(src: asyncio.StreamReader, pipe: _Pipe) -> None:
                while data := await src.read(65536):
                    pipe.put(data)

            pumps = [asyncio.ensure_future(pump(reader, pipes[0])), asyncio.ensure_future(pump(up_reader, pipes[1]))]
            try:
                await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
            except asyncio.CancelledError:  # the emulator ends with the link still open: no traceback
                pass
            finally:
                for task in pumps:
                    task.cancel()
                for pipe in pipes:
                    pipe.close()
                    self.pipes.remove(pipe)
                for w in (writer, up_writer):
                    w.close()

        return await asyncio.start_server(serve, *listen)

    async def udp(self, listen: tuple[str, int], upstream: tuple[str, int]) -> asyncio.DatagramTransport:
        loop = asyncio.get_running_loop()
        emulator = self
        clients: dict[tuple[str, int], tuple[_Pipe, _Pipe]] = {}
        backs: list[socket.socket] = []

        class Front(asyncio.DatagramProtocol):
            def connection_made(self, transport: asyncio.BaseTransport) -> None:
                self.transport = cast(asyncio.DatagramTransport, transport)

            def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
                pipes = clients.get(addr)
                if pipes is None:
                    pipes = clients[addr] = self.open(addr)
                pipes[0 if not emulator.zenoh_udp or best_effort(data) else 1].put(data)

            def connection_lost(self, exc: Exception | None) -> None:
                for back in backs:
                    loop.remove_reader(back)
                    back.close()

            def open(self, addr: tuple[str, int]) -> tuple[_Pipe, _Pipe]:
                """A socket of its own to the upstream for a new client, and pipes each way: the
                lossy one, and (zenoh's reliable frames) the one shaped as a stream."""
                front = self.transport
                back = socket.socket(socket.AF_INET6 if ":" in upstream[0] else socket.AF_INET, socket.SOCK_DGRAM)
                back.connect(upstream)
                back.setblocking(False)
                backs.append(back)

                def send_down(data: bytes) -> None:
                    front.sendto(data, addr)

                def send_up(data: bytes) -> None:
                    with contextlib.suppress(BlockingIOError, ConnectionRefusedError):
                        back.send(data)

                up = (_Pipe(emulator.shaper(True), send_up, emulator), _Pipe(emulator.shaper(False), send_up, emulator))
                down = (_Pipe(emulator.shaper(True), send_down, emulator),
                        _Pipe(emulator.shaper(False), send_down, emulator))

                def readable() -> None:
                    with contextlib.suppress(BlockingIOError, ConnectionRefusedError):
                        while True:
                            data = back.recv(65536)
                            down[0 if not emulator.zenoh_udp or best_effort(data) else 1].put(data)

                loop.add_reader(back, readable)
                emulator.pipes += [*up, *down]
                return up

        transport, _ = await loop.create_datagram_endpoint(Front, local_addr=listen)
        return transport


def _address(text: str, what: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or host not in ("127.0.0.1", "localhost", "::1", "[::1]"):
        raise InputError(f"{what} '{text}' is not a loopback HOST:PORT (the emulator stays on this machine)")
    return host.strip("[]"), int(port)


async def _main(spec: LinkSpec, tcp: list[tuple[tuple[str, int], tuple[str, int]]],
                udp: list[tuple[tuple[str, int], tuple[str, int]]], seed: int, epoch: float | None,
                zenoh_udp: bool = False) -> None:
    emulator = Emulator(spec, seed, epoch, zenoh_udp)
    done = asyncio.Event()
    loop = asyncio.get_running_loop()
    loop.add_signal_handler(signal.SIGUSR1, emulator.set_cut, True)
    loop.add_signal_handler(signal.SIGUSR2, emulator.set_cut, False)
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        loop.add_signal_handler(sig, done.set)
    orphaned = threading.Event()  # the launcher is gone (its lifeline broke): stop as on SIGTERM
    if watch_lifeline(orphaned):
        threading.Thread(target=lambda: (orphaned.wait(), loop.call_soon_threadsafe(done.set)),
                         name="lifeline-to-loop", daemon=True).start()
    servers = [await emulator.tcp(a, b) for a, b in tcp]
    transports = [await emulator.udp(a, b) for a, b in udp]
    schedule = loop.create_task(emulator.schedule())
    print("ready", flush=True)
    await done.wait()
    schedule.cancel()
    for server in servers:
        server.close()
    for transport in transports:
        transport.close()
    print(f"forwarded {emulator.forwarded}, dropped {emulator.dropped}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim_harness.linkemu", description=__doc__.split("\n\n")[0])
    parser.add_argument("--link", default="", help="delay=100ms,jitter=50ms,loss=20%%,rate=1mbit,cut=10s+5s")
    parser.add_argument("--tcp", action="append", default=[], metavar="LISTEN=UPSTREAM")
    parser.add_argument("--udp", action="append", default=[], metavar="LISTEN=UPSTREAM")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--epoch", type=float, help="wall-clock time [s since 1970] that partitions count from")
    parser.add_argument("--zenoh-udp", action="store_true",
                        help="the UDP side carries a zenoh session: lose best-effort frames only")
    args = parser.parse_args(argv)
    try:
        spec = parse_link(args.link)
        pairs = {kind: [(_address(a, "listen address"), _address(b, "upstream address"))
                        for a, _, b in (x.partition("=") for x in getattr(args, kind))] for kind in ("tcp", "udp")}
        asyncio.run(_main(spec, pairs["tcp"], pairs["udp"], args.seed, args.epoch, args.zenoh_udp))
    except InputError as exc:
        print(f"linkemu: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
