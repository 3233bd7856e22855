"""`swarm view` during a lockstep run: a Foxglove WebSocket client and a headless Chromium on the
built-in page each see every boat of the fleet, where the run's own recording says it was."""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import math
import queue
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import pytest
import websockets
from mcap.reader import make_reader

from swarm.runtime.session import SessionOptions
from swarm.wire import codec, keys, schemas
from tests.foxglove_helpers import Protobuf, foxglove_readable
from tests.zenoh_helpers import ROOT, wait_until

pytestmark = pytest.mark.slow
CHROMIUM = Path("/usr/bin/chromium")
FLEET = "paper-straight"
NODES = ("L1", "L2", "F1")
RATE_HZ = 20.0
KEPT_EVERY = 4  # a lockstep recording keeps the states of every 4th tick (5 Hz of 20)


def _lines(stream: IO[bytes], into: queue.Queue[str]) -> None:
    for raw in iter(stream.readline, b""):
        into.put(raw.decode(errors="replace").strip())


def _wait_line(lines: queue.Queue[str], pattern: str, timeout_s: float) -> re.Match[str]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with contextlib.suppress(queue.Empty):
            found = re.search(pattern, lines.get(timeout=max(0.01, deadline - time.monotonic())))
            if found:
                return found
    raise AssertionError(f"no line matching {pattern!r} within {timeout_s:g} s")


def _end(process: subprocess.Popen[bytes], sig: int = signal.SIGTERM, timeout_s: float = 30.0) -> None:
    if process.poll() is None:
        process.send_signal(sig)
        try:
            process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


class LiveRun:
    """A lockstep run of paper-straight (long; stopped by `stop`) with `swarm view` attached."""

    def __init__(self, folder: Path) -> None:
        self.out = folder / "run"
        self.log = (folder / "launcher.log").open("wb")
        self.launcher = subprocess.Popen(
            [sys.executable, "-m", "swarm", "sim", "run", FLEET, "--engine", "processes", "--clock", "lockstep",
             "--duration", "600", "--out", str(self.out)], cwd=ROOT, stdin=subprocess.DEVNULL, stdout=self.log,
            stderr=subprocess.STDOUT)
        self.view: subprocess.Popen[bytes] | None = None
        self.topics: dict[str, str] = {}  # the recording's, with their kinds
        port = self._router_port()
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.view = subprocess.Popen(
            [sys.executable, "-m", "swarm", "view", "--fleet", FLEET, "--clock", "lockstep", "--port", "0",
             "--http-port", "0", "--connect", f"tcp/127.0.0.1:{port}"], cwd=ROOT, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=(folder / "view.log").open("wb"))
        lines: queue.Queue[str] = queue.Queue()
        assert self.view.stdout is not None
        threading.Thread(target=_lines, args=(self.view.stdout, lines), daemon=True).start()
        self.ws_url = _wait_line(lines, r"^foxglove: (ws://\S+)$", 60.0).group(1)
        self.page_url = _wait_line(lines, r"^page: (http://\S+)$", 10.0).group(1)

    def _router_port(self) -> int:
        """From the launcher's `SWARM_CONNECT=tcp/127.0.0.1:PORT` line, as a user would attach."""
        found: list[int] = []

        def look() -> bool:
            text = (self.out.parent / "launcher.log").read_text(errors="replace")
            found.extend(int(m) for m in re.findall(r"^SWARM_CONNECT=tcp/127\.0\.0\.1:(\d+)$", text, re.M))
            return bool(found) or self.launcher.poll() is not None

        assert wait_until(look, 30.0, 0.1) and found, "the launcher printed no SWARM_CONNECT line"
        return found[0]

    def stop(self) -> dict[tuple[str, int], dict[str, Any]]:
        """End the view and the run (SIGINT, as Ctrl-C); the recording's states by (id, tick)."""
        if self.view is not None:
            _end(self.view)
        _end(self.launcher, signal.SIGINT, 60.0)
        self.log.close()
        states = {}
        with (self.out / "run.mcap").open("rb") as fh:
            for _s, channel, message in make_reader(fh).iter_messages():
                self.topics[channel.topic] = channel.metadata["kind"]
                if channel.topic.endswith("/state"):
                    assert channel.metadata["every"] == str(KEPT_EVERY)
                    d = json.loads(message.data)
                    states[(d["id"], d["seq"])] = d
        return states


@contextlib.contextmanager
def live_run(folder: Path) -> Iterator[LiveRun]:
    run = LiveRun(folder)
    try:
        yield run
    finally:
        if run.view is not None:
            _end(run.view)
        _end(run.launcher, signal.SIGINT, 60.0)


async def _foxglove_client(url: str, timeout_s: float) -> dict[str, Any]:
    """Subscribe to every channel the server advertises; collect until every node's states moved."""
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        channels: dict[int, dict[str, Any]] = {}
        subscribed: dict[int, dict[str, Any]] = {}
        got: dict[str, list[tuple[int, bytes]]] = {}
        ops = []
        deadline = time.monotonic() + timeout_s

        def enough() -> bool:
            seqs = [{json.loads(d)["seq"] for _t, d in got.get(f"swarm/{FLEET}/vessel/{n}/state", [])} for n in NODES]
            # The view draws the newest complete tick; the recording keeps every KEPT_EVERY-th: wait for
            # three scenes that fall on a kept tick, so that the picture can be held to the recording.
            kept = [t for t, _d in got.get(f"swarm/{FLEET}/view/scene", [])
                    if round(t * RATE_HZ / 1e9) % KEPT_EVERY == 0]
            return all(len(s) >= 5 for s in seqs) and len(kept) >= 3 and all(
                got.get(f"swarm/{FLEET}/{t}") for t in ("view/tf", "status", "sim/clock"))

        while not enough() and time.monotonic() < deadline:
            with contextlib.suppress(TimeoutError):
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.05, deadline - time.monotonic()))
                if isinstance(frame, str):
                    message = json.loads(frame)
                    ops.append(message["op"])
                    if message["op"] == "advertise":
                        new = []
                        for channel in message["channels"]:
                            channels[channel["id"]] = channel
                            sub = len(subscribed) + 1
                            subscribed[sub] = channel
                            new.append({"id": sub, "channelId": channel["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                    elif message["op"] == "status" and (refused := re.match(r"Unknown channel ID: (\d+)$",
                                                                            message.get("message", ""))):
                        # The SDK sends an advertisement before it enters the channel in the client's
                        # table (foxglove-sdk 0.30, connected_client.rs): a client as quick as this one
                        # can subscribe in between. Foxglove's app would miss that topic; we ask again.
                        channel_id = int(refused.group(1))
                        sub = next(k for k, c in subscribed.items() if c["id"] == channel_id)
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": sub, "channelId": channel_id}]}))
                elif frame[0] == 1:  # message data: subscription id, log time [ns], payload
                    sub, log_time = int.from_bytes(frame[1:5], "little"), int.from_bytes(frame[5:13], "little")
                    got.setdefault(subscribed[sub]["topic"], []).append((log_time, bytes(frame[13:])))
        return {"ops": ops, "channels": channels, "got": got}


def test_a_foxglove_client_sees_the_fleet_live(tmp_path):
    with live_run(tmp_path) as run:
        seen = asyncio.run(_foxglove_client(run.ws_url, 60.0))
        recorded = run.stop()
    assert seen["ops"][0] == "serverInfo"
    channels = {c["topic"]: c for c in seen["channels"].values()}
    # The recording's channels, but for alerts and their log lines (none came while the view ran), and the status.
    expected = {t for t, kind in run.topics.items() if kind not in ("alert", "log")} | {f"swarm/{FLEET}/status"}
    assert expected <= set(channels), expected - set(channels)
    got = seen["got"]
    decoder = Protobuf()
    compared = 0
    for node in NODES:
        channel = channels[f"swarm/{FLEET}/vessel/{node}/state"]
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == (
            "json", "swarm.VesselState", "jsonschema")
        schema = json.loads(channel["schema"])
        assert foxglove_readable(schema) == []
        states = [(t, json.loads(d)) for t, d in got[channel["topic"]]]
        assert len({s["seq"] for _t, s in states}) >= 5
        for log_time, state in states:
            assert set(state) == set(schema["properties"]) and state["id"] == node
            assert log_time == round(state["seq"] / RATE_HZ * 1e9)  # simulated time, as in the recording
            mine = recorded.get((node, state["seq"]))
            if mine is not None:
                assert (state["x"], state["y"], state["theta"]) == (mine["x"], mine["y"], mine["theta"])
                compared += 1
        first, last = states[0][1], states[-1][1]
        assert last["seq"] > first["seq"] and last["x"] - first["x"] > 0.0  # heading north at 0.5 m/s
    assert compared >= 3  # the recording keeps the states of the picture's ticks (every 4th), the view its newest
    # The picture: each node drawn where the recording has it at the scene's tick. (The first scenes
    # after the view joins lack the virtual leaders, whose states run 20 ticks ahead of the clock.)
    scene_channel = channels[f"swarm/{FLEET}/view/scene"]
    data = base64.b64decode(scene_channel["schema"])
    drawn = 0
    for log_time, payload in got[scene_channel["topic"]]:
        scene = decoder.decode(scene_channel["schemaName"], data, payload)
        entities = {e.id: e for e in scene.entities}
        tick = round(log_time * RATE_HZ / 1e9)
        for node, entity in (("F1", "hull/F1"), ("L1", "leader/L1"), ("L2", "leader/L2")):
            mine = recorded.get((node, tick))
            if entity in entities and mine is not None:
                primitive = entities[entity].cubes or entities[entity].arrows
                assert (primitive[0].pose.position.x, primitive[0].pose.position.y) == (mine["x"], mine["y"])
                drawn += 1
    assert {"leader/L1", "leader/L2", "hull/F1", "point/F1", "slot/F1", "links/F1"} <= set(entities)
    assert drawn >= 3
    # The supervisor's status: every node, alive, with the fields its schema names.
    status = json.loads(got[f"swarm/{FLEET}/status"][-1][1])
    assert json.loads(channels[f"swarm/{FLEET}/status"]["schema"]) == schemas.STATUS_SCHEMA
    assert [n["id"] for n in status["nodes"]] == list(NODES) and all(n["alive"] for n in status["nodes"])
    node_fields = set(schemas.STATUS_SCHEMA["properties"]["nodes"]["items"]["properties"])
    assert all(set(n) == node_fields for n in status["nodes"])


@contextlib.contextmanager
def chromium(url: str, profile: Path) -> Iterator[str]:
    """Headless Chromium on `url`; yields the DevTools WebSocket of that page."""
    browser = subprocess.Popen(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={profile}", "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
         "--window-size=1280,800", url], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, start_new_session=True)
    try:
        lines: queue.Queue[str] = queue.Queue()
        assert browser.stderr is not None
        threading.Thread(target=_lines, args=(browser.stderr, lines), daemon=True).start()
        port = _wait_line(lines, r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", 60.0).group(1)
        pages: list[str] = []

        def page_open() -> bool:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as reply:
                targets = json.load(reply)
            pages[:] = [t["webSocketDebuggerUrl"] for t in targets if t.get("type") == "page" and t["url"] == url]
            return bool(pages)

        assert wait_until(page_open, 30.0, 0.2), f"chromium did not open {url}"
        yield pages[0]
    finally:
        _end(browser, timeout_s=10.0)


READ_PAGE = """(() => {
  if (!document.getElementById("chart")) return JSON.stringify(null);  // not parsed yet
  const box = r => [r.left, r.top, r.width, r.height];
  const drawn = Array.from(document.querySelectorAll("g.boat")).filter(g => g.transform.baseVal.numberOfItems);
  const boats = drawn.map(g => {
    const m = g.transform.baseVal.consolidate().matrix;
    return {id: g.dataset.id, x: +g.dataset.x, y: +g.dataset.y, seq: +g.dataset.seq, updates: +g.dataset.updates,
            moved: +g.dataset.movedM, mode: g.dataset.mode, sx: m.e, sy: m.f,
            hull: box(g.querySelector(".hull").getBoundingClientRect())};
  });
  return JSON.stringify({boats, svg: box(document.getElementById("chart").getBoundingClientRect()),
                         slots: document.querySelectorAll("circle.slot").length,
                         links: document.querySelectorAll("line.link").length,
                         rows: Array.from(document.querySelectorAll("#nodes tr")).map(
                           tr => Array.from(tr.cells).map(c => c.textContent)),
                         alerts: Array.from(document.querySelectorAll("#alerts li")).map(li => li.textContent)});
})()"""


ALERT = "F1: test.alert: raised by the page test"


async def _read_page(page_ws: str, timeout_s: float, between: Callable[[], None]) -> list[dict[str, Any]]:
    """What the page says it drew, read every 0.3 s (calling `between` each time) until every boat
    has moved a metre, the alert is listed and one read drew every boat at a tick whose states the
    recording keeps (every 4th: a lockstep recording samples them) (bounded)."""
    reads: list[dict[str, Any]] = []
    async with websockets.connect(page_ws, max_size=None) as cdp:
        deadline = time.monotonic() + timeout_s
        for call in range(1, 10_000):
            await cdp.send(json.dumps({"id": call, "method": "Runtime.evaluate",
                                       "params": {"expression": READ_PAGE, "returnByValue": True}}))
            while True:
                reply = json.loads(await asyncio.wait_for(cdp.recv(), timeout=10.0))
                if reply.get("id") == call:
                    break
            result = reply["result"]
            assert "exceptionDetails" not in result, result
            read = json.loads(result["result"]["value"])
            if read is not None:
                reads.append(read)
            boats = {b["id"]: b for b in (read or {"boats": []})["boats"]}
            # A read before the first state draws no boat: it is not a read of a kept tick.
            kept = any(sorted(b["id"] for b in r["boats"]) == sorted(NODES)
                       and all(b["seq"] % KEPT_EVERY == 0 for b in r["boats"]) for r in reads)
            if len(reads) >= 2 and all(n in boats and boats[n]["updates"] >= 3 and boats[n]["moved"] > 1.0
                                       for n in NODES) and ALERT in read["alerts"] and kept:
                break
            if time.monotonic() > deadline:
                break
            between()
            await asyncio.sleep(0.3)
    return reads


def test_the_built_in_page_draws_every_boat_moving(tmp_path):
    if not CHROMIUM.is_file():
        reason = f"no {CHROMIUM} to open the page in (Debian: apt-get install chromium)"
        print(f"skipped: {reason}")
        pytest.skip(reason)
    with live_run(tmp_path) as run:
        # An alert of F1's, put on its key until the page lists it (the run's own come before the view joins).
        session = SessionOptions(listen=("tcp/127.0.0.1:0",), connect=(run.endpoint,)).open()
        try:
            publisher = session.declare_publisher(keys.alert(FLEET, "F1"))
            alert = codec.encode(codec.Alert("F1", 0.0, "warning", "test.alert", "raised by the page test"))
            with chromium(run.page_url, tmp_path / "chromium-profile") as page:
                reads = asyncio.run(_read_page(page, 60.0, lambda: publisher.put(alert)))
        finally:
            session.close()
        recorded = run.stop()
    first = {b["id"]: b for b in reads[0]["boats"]}
    last = reads[-1]
    boats = {b["id"]: b for b in last["boats"]}
    assert sorted(boats) == sorted(NODES), "every boat of the fleet is drawn"
    assert last["slots"] == 1 and last["links"] == 2  # F1's slot, and its links to L1 and L2
    # The table: every node with the mode its boat is drawn in; the alert in the list.
    assert {row[0]: row[1] for row in last["rows"]} == {b["id"]: b["mode"] for b in boats.values()}
    assert boats["F1"]["mode"] == "formation" and ALERT in last["alerts"], last["alerts"]
    left, top, width, height = last["svg"]
    for b in boats.values():
        assert b["moved"] > 1.0 and b["updates"] >= 3
        assert b["seq"] > first.get(b["id"], {"seq": -1})["seq"]  # redrawn at later ticks between two reads
        hl, ht, hw, hh = b["hull"]
        assert hw > 0 and hh > 0 and left <= hl and hl + hw <= left + width and top <= ht and ht + hh <= top + height
    # Drawn where the recording has it at that tick (4 decimals), wherever the recording kept that tick.
    compared = 0
    for read in reads:
        for b in read["boats"]:
            mine = recorded.get((b["id"], b["seq"]))
            if mine is not None:
                assert math.hypot(b["x"] - mine["x"], b["y"] - mine["y"]) < 1e-4
                compared += 1
    assert compared >= len(NODES)
    # Drawn to scale, north up and east to the right: screen offsets follow the NED offsets.
    scale = (boats["L2"]["sx"] - boats["L1"]["sx"]) / (boats["L2"]["y"] - boats["L1"]["y"])
    assert scale > 0
    for a in boats.values():
        for b in boats.values():
            assert a["sx"] - b["sx"] == pytest.approx(scale * (a["y"] - b["y"]), abs=0.05)
            assert a["sy"] - b["sy"] == pytest.approx(-scale * (a["x"] - b["x"]), abs=0.05)
