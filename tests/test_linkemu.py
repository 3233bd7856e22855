"""The link emulator against what it was asked: delay distribution, loss ratio, order, partition.

The emulator runs its asyncio loop on a thread of the test; datagrams and bytes go through it on
loopback between the test's own sockets, each stamped with its send time and sequence number.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import socket
import struct
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from sim_harness.linkemu import Emulator, LinkSpec, best_effort, parse_link
from swarm.runtime import processes
from vessel.errors import InputError


def free_port(kind: int) -> int:
    """A loopback port of this test worker's share (swarm.runtime.processes.PORT_SHARE_ENV)."""
    return processes.free_udp_port() if kind == socket.SOCK_DGRAM else processes.free_port()


@contextmanager
def running(spec: LinkSpec, kind: str, upstream: int,
            zenoh_udp: bool = False) -> Iterator[tuple[Emulator, int, asyncio.AbstractEventLoop]]:
    loop = asyncio.new_event_loop()
    emulator: list[Emulator] = []
    tasks: list[asyncio.Future[None]] = []
    port = free_port(socket.SOCK_DGRAM if kind == "udp" else socket.SOCK_STREAM)
    ready = threading.Event()

    async def start() -> None:
        emulator.append(Emulator(spec, seed=5, zenoh_udp=zenoh_udp))
        opener = emulator[0].udp if kind == "udp" else emulator[0].tcp
        await opener(("127.0.0.1", port), ("127.0.0.1", upstream))
        tasks.append(asyncio.ensure_future(emulator[0].schedule()))  # the link's partitions, counted from now
        ready.set()

    thread = threading.Thread(target=lambda: (loop.run_until_complete(start()), loop.run_forever()), daemon=True)
    thread.start()
    assert ready.wait(5.0)
    try:
        yield emulator[0], port, loop
    finally:
        loop.call_soon_threadsafe(loop.stop)
        thread.join(5.0)
        tasks = asyncio.all_tasks(loop)
        for task in tasks:
            task.cancel()
        if tasks:
            async def settle() -> None:
                await asyncio.gather(*tasks, return_exceptions=True)

            loop.run_until_complete(settle())
        loop.close()


def test_datagrams_are_delayed_jittered_lost_and_kept_in_order_as_asked():
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(1.0)
    spec = parse_link("delay=100ms,jitter=50ms,loss=20%")
    got: list[tuple[int, float]] = []

    def receive() -> None:  # on its own thread, so that each arrival is timed when it comes
        with contextlib.suppress(TimeoutError):
            while len(got) < 1000:  # bounded: the socket times out a second after the last datagram
                k, t = struct.unpack("!Id", sink.recv(64))
                got.append((k, time.monotonic() - t))

    receiver = threading.Thread(target=receive)
    receiver.start()
    with running(spec, "udp", sink.getsockname()[1]) as (_, port, _loop):
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sent = 250
        for k in range(sent):
            out.sendto(struct.pack("!Id", k, time.monotonic()), ("127.0.0.1", port))
            time.sleep(0.012)
        receiver.join(10.0)
        out.close()
    sink.close()
    seqs = [k for k, _ in got]
    delays = [d for _, d in got]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)  # first in, first out; none doubled
    # 20 % loss over 250 datagrams: the received share has a standard deviation of 0.025.
    assert 0.72 <= len(got) / sent <= 0.88, len(got)
    assert min(delays) >= 0.050 - 0.002  # never before delay - jitter
    # A busy machine only makes datagrams later (the emulator's, the sender's and the receiver's
    # threads wait for a core), so the bounds that hold anywhere are from below; how close to the
    # due times they come is a benchmark (bench/bench_links.py). Above: nothing held a second.
    assert max(delays) <= 1.0
    mean = sum(delays) / len(delays)
    # Uniform 50-150 ms has mean 100 ms; first-in first-out at 12 ms spacing lifts it by some ms.
    assert mean >= 0.095, mean


def test_a_stream_is_delayed_whole_and_in_order_and_a_partition_holds_it_until_the_heal():
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    with running(parse_link("delay=80ms,jitter=20ms"), "tcp", server.getsockname()[1]) as (emu, port, loop):
        client = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        server.settimeout(5.0)
        conn, _ = server.accept()
        conn.settimeout(5.0)
        started = time.monotonic()
        payload = bytes(range(256)) * 40
        client.sendall(payload)
        got = b""
        while len(got) < len(payload):
            got += conn.recv(65536)
        assert got == payload  # nothing lost or reordered on a stream
        assert 0.060 - 0.002 <= time.monotonic() - started <= 0.5
        done = threading.Event()
        loop.call_soon_threadsafe(lambda: (emu.set_cut(True), done.set()))
        assert done.wait(2.0)
        client.sendall(b"held")
        conn.settimeout(0.4)
        with pytest.raises(TimeoutError):
            conn.recv(16)  # cut: the bytes wait, as behind a radio that is out of reach
        healed = time.monotonic()
        loop.call_soon_threadsafe(emu.set_cut, False)
        conn.settimeout(2.0)
        assert conn.recv(16) == b"held"
        assert time.monotonic() - healed < 0.5
        client.close()
        conn.close()
    server.close()


def test_a_cut_link_drops_every_datagram_and_a_heal_lets_them_through_again():
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    with running(parse_link("delay=5ms"), "udp", sink.getsockname()[1]) as (emu, port, loop):
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sink.settimeout(2.0)
        out.sendto(b"before", ("127.0.0.1", port))
        assert sink.recv(16) == b"before"
        done = threading.Event()
        loop.call_soon_threadsafe(lambda: (emu.set_cut(True), done.set()))
        assert done.wait(2.0)
        for _ in range(20):
            out.sendto(b"during", ("127.0.0.1", port))
        sink.settimeout(0.3)
        with pytest.raises(TimeoutError):
            sink.recv(16)
        assert emu.dropped == 20
        loop.call_soon_threadsafe(emu.set_cut, False)
        sink.settimeout(2.0)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:  # the heal is carried out on the emulator's thread
            out.sendto(b"after", ("127.0.0.1", port))
            try:
                assert sink.recv(16) == b"after"
                break
            except TimeoutError:
                continue
        else:
            raise AssertionError("nothing came through after the heal")
        out.close()
    sink.close()


def test_zenoh_over_udp_loses_best_effort_frames_only_and_delays_a_lost_reliable_one():
    """Datagrams that begin as zenoh's frames do (id 5, R flag 0x20): a best-effort one (a state) is
    lost at the link's rate; a reliable one never, but one retransmission timeout late, in order."""
    assert [best_effort(bytes([h, 0])) for h in (0x05, 0x06, 0x25, 0x26, 0x04, 0x01)] == [
        True, True, False, False, False, False]  # frame, fragment; their reliable kind; keep-alive, init
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(1.0)
    got: list[tuple[int, int, float]] = []

    def receive() -> None:
        with contextlib.suppress(TimeoutError):
            while len(got) < 400:
                data = sink.recv(64)
                k, t = struct.unpack("!Id", data[1:])
                got.append((data[0], k, time.monotonic() - t))

    receiver = threading.Thread(target=receive)
    receiver.start()
    with running(parse_link("delay=10ms,loss=30%,rto=100ms"), "udp", sink.getsockname()[1], zenoh_udp=True) as (
            _, port, _loop):
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for k in range(150):
            for header in (0x05, 0x25):
                out.sendto(bytes([header]) + struct.pack("!Id", k, time.monotonic()), ("127.0.0.1", port))
            time.sleep(0.005)
        receiver.join(10.0)
        out.close()
    sink.close()
    reliable = [(k, d) for h, k, d in got if h == 0x25]
    lossy = [k for h, k, _ in got if h == 0x05]
    assert [k for k, _ in reliable] == list(range(150))  # every one, in order
    assert 0.55 <= len(lossy) / 150 <= 0.85, len(lossy)  # 30 % lost: a standard deviation of 0.037
    late = sum(d >= 0.1 for _, d in reliable)  # a lost one came 100 ms late (and, in order, some behind it)
    assert late >= 20, late


def _arrivals(spec: LinkSpec, sizes: list[int], spacing_s: float,
              wait_s: float) -> tuple[dict[int, tuple[float, float]], Emulator]:
    """Send datagrams of `sizes` bytes `spacing_s` apart through a link; for each that came through,
    by number, when it was sent and when it arrived [s after the emulator started] (a receiving
    thread times each; bounded by `wait_s` after the last)."""
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(wait_s)
    got: dict[int, tuple[float, float]] = {}

    def receive() -> None:
        with contextlib.suppress(TimeoutError):
            while len(got) < len(sizes):
                k, sent = struct.unpack("!Id", sink.recv(65536)[:12])
                got[k] = (sent, time.monotonic())

    receiver = threading.Thread(target=receive)
    receiver.start()
    with running(spec, "udp", sink.getsockname()[1]) as (emu, port, _loop):
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for k, size in enumerate(sizes):
            out.sendto(struct.pack("!Id", k, time.monotonic()).ljust(size, b"\0"), ("127.0.0.1", port))
            if spacing_s:
                time.sleep(spacing_s)
        receiver.join(wait_s + 10.0)
        out.close()
    sink.close()
    return {k: (a - emu.started, b - emu.started) for k, (a, b) in got.items()}, emu


def test_a_rate_limit_spaces_datagrams_by_their_size_and_drops_those_that_would_wait_past_the_queue():
    # 400 kbit/s: a datagram of 1000 bytes takes 20 ms; 40 sent at once, a queue of 0.3 s keeps about 15.
    got, emu = _arrivals(parse_link("rate=400kbit,queue=300ms"), [1000] * 40, 0.0, 1.0)
    assert 14 <= len(got) <= 17 and emu.dropped == 40 - len(got), (len(got), emu.dropped)
    assert sorted(got) == list(range(len(got)))  # the first ones pass, the tail is dropped
    arrivals = [got[k][1] for k in sorted(got)]
    gaps = [b - a for a, b in itertools.pairwise(arrivals)]
    assert 0.015 <= sum(gaps) / len(gaps) <= 0.025, gaps  # one link time each


def test_a_scheduled_partition_drops_what_comes_in_while_it_lasts():
    # cut=0.4s+0.4s: datagrams every 20 ms for 1.2 s; those sent from 0.4 to 0.8 s are dropped.
    got, emu = _arrivals(parse_link("cut=0.4s+0.4s"), [16] * 60, 0.02, 0.5)
    assert emu.dropped == 60 - len(got) > 0
    sent = {k: t for k, (t, _) in got.items()}
    # None of the cut passed (100 ms of margin each side for a loaded machine's scheduling).
    assert all(not 0.5 <= t <= 0.7 for t in sent.values()), sent
    missing = set(range(60)) - set(got)
    assert max(missing) - min(missing) + 1 == len(missing), missing  # one hole: the cut
    assert sent[min(missing) - 1] >= 0.25 and sent[max(missing) + 1] <= 0.95, sent  # the rest passed


def test_link_settings_are_parsed_with_units_and_mistakes_are_one_sentence():
    spec = parse_link("delay=0.1s, jitter=50ms, loss=20%, rate=1mbit, cut=30s+5s")
    assert (spec.delay_s, spec.jitter_s, spec.loss, spec.rate_bps, spec.over) == (0.1, 0.05, 0.2, 1e6, "udp")
    assert parse_link("over=tcp").over == "tcp" and parse_link(spec.describe()) == spec
    assert spec.partitions == ((30.0, 5.0),)
    for bad, word in (("delay=fast", "delay"), ("loss=120%", "loss"), ("jitter=80ms,delay=50ms", "jitter"),
                      ("drop=3", "drop=3"), ("cut=30s", "cut"), ("over=sctp", "over")):
        with pytest.raises(InputError, match=word):
            parse_link(bad)
