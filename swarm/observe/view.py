"""`swarm view`: a fleet live, in Foxglove and in a plain browser.

- A Foxglove WebSocket server (the Foxglove SDK's, subprotocol "foxglove.sdk.v1") with the channels
  of a recording (`swarm.observe.bridge`): every node's state, telemetry and alerts, the formation, the
  world's clock, the fleet's picture (scene, frame transform, geographic fixes, alert log), and the
  supervisor's status on swarm/<fleet>/status.
- A small web page over HTTP, built in (no script from elsewhere): a chart of the hulls, control
  points, slots and leader links, every node's mode and error, the alerts and the status. It polls
  `picture.json` from the same server.

The bridging is kept cheap: Zenoh callbacks only store payloads (telemetry: the newest per key); a
loop at `rate_hz` decodes them, forwards the newest state and telemetry of each node (alerts and
the formation all of them; the formation again every 5 s, for clients that join later), draws the
picture once and refreshes the page's JSON. The status is asked of the supervisor once a second on a
thread of its own.
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
import time
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

import foxglove
import zenoh

from formation_config.model import Formation
from swarm.observe.bridge import Bridge, ChannelSpec, Out
from swarm.runtime.reach import query_status
from swarm.runtime.session import Declared, direct
from swarm.wire import codec, keys

PAGE = resources.files("swarm.observe").joinpath("static/view.html")
QUEUE_LIMIT = 50_000  # samples waiting for the loop; beyond, the oldest go
FORMATION_EVERY_S = 5.0


class _PageServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, address: tuple[str, int], view: View) -> None:
        self.view = view
        super().__init__(address, _PageHandler)


class _PageHandler(BaseHTTPRequestHandler):
    server: _PageServer

    def do_GET(self) -> None:
        path = self.path.split("?", 1)[0]
        if path in ("/", "/index.html"):
            self._send(200, "text/html; charset=utf-8", self.server.view.page)
        elif path == "/picture.json":
            self._send(200, "application/json", self.server.view.picture_json)
        else:
            self._send(404, "text/plain; charset=utf-8", b"not found: try / or /picture.json\n")

    def _send(self, code: int, content_type: str, body: bytes) -> None:
        self.send_response(code)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: Any) -> None:  # quiet: a poll every fraction of a second
        pass


class View:
    def __init__(self, session: zenoh.Session, formation: Formation, formation_text: str, lockstep: bool,
                 host: str = "127.0.0.1", port: int = 8765, http_port: int = 8766,
                 origin: tuple[float, float] | None = None, rate_hz: float = 5.0) -> None:
        self.session = session
        self.fleet = formation.fleet
        self.formation_text = formation_text
        self.host, self.port, self.http_port = host, port, http_port
        self.rate_hz = rate_hz
        self.bridge = Bridge(self.fleet, lockstep, formation, origin, scenes=False)
        self.page = PAGE.read_bytes()
        self.picture_json = json.dumps(self.bridge.picture.snapshot([], 0.0) if self.bridge.picture else {}).encode()
        self.status: dict[str, Any] | None = None
        self._status_new = False
        self._queue: deque[tuple[str, bytes]] = deque(maxlen=QUEUE_LIMIT)
        self._telemetry: dict[str, bytes] = {}
        self._lock = threading.Lock()
        self._declared = Declared()  # undeclared together at the end
        self._channels: dict[str, foxglove.Channel] = {}
        self._formation_sent = 0.0
        self.rejected = 0
        self.forwarded = 0

    # --- Zenoh in: store only -------------------------------------------------------------------

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        if key.endswith("/telemetry"):
            with self._lock:
                self._telemetry[key] = payload  # the newest is enough: telemetry may be sampled
        else:
            self._queue.append((key, payload))

    def start(self) -> None:
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=f"swarm {self.fleet}", host=self.host, port=self.port,
                                                context=self.context)
        except Exception as exc:
            raise OSError(f"the Foxglove WebSocket server cannot listen on {self.host}:{self.port}: {exc}") from exc
        try:
            self.http = _PageServer((self.host, self.http_port), self)
        except OSError as exc:
            self.server.stop()
            raise OSError(f"the web page cannot be served on {self.host}:{self.http_port}: {exc}") from exc
        threading.Thread(target=self.http.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True).start()
        f = self.fleet
        for key in (f"swarm/{f}/vessel/**", keys.formation(f), keys.sim_clock(f), keys.all_contacts(f)):
            self._declared.add(self.session.declare_subscriber(key, direct(self._on_sample)))
        self._send_formation()
        http_host = f"[{self.host}]" if ":" in self.host else self.host
        print(f"foxglove: ws://{http_host}:{self.server.port}", flush=True)
        print(f"page: http://{http_host}:{self.http.server_port}/", flush=True)

    # --- Foxglove out ---------------------------------------------------------------------------

    def _channel(self, spec: ChannelSpec) -> foxglove.Channel:
        channel = self._channels.get(spec.topic)
        if channel is None:
            schema = foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema)
            channel = foxglove.Channel(spec.topic, schema=schema, message_encoding=spec.encoding,
                                       context=self.context, metadata=dict(spec.metadata))
            self._channels[spec.topic] = channel
        return channel

    def _publish(self, outs: list[Out]) -> None:
        """Log every message of a batch, except that a sampled channel logs only its newest."""
        newest: dict[str, Out] = {}
        for out in outs:
            if out.channel.sampled:
                newest[out.channel.topic] = out
            else:
                self._channel(out.channel).log(out.data, log_time=out.log_time_ns)
                self.forwarded += 1
        for out in newest.values():
            self._channel(out.channel).log(out.data, log_time=out.log_time_ns)
            self.forwarded += 1

    def _send_formation(self) -> None:
        """The formation, again every FORMATION_EVERY_S, so that a client that joins later has it too."""
        message = codec.FormationMessage(self.fleet, self.formation_text)
        self._publish(self.bridge.accept(keys.formation(self.fleet), message))
        self._formation_sent = time.monotonic()

    def _poll_status(self, stop: threading.Event) -> None:
        while not stop.is_set():
            with contextlib.suppress(zenoh.ZError):
                report = query_status(self.session, self.fleet, 1.0)
                if report is not None:
                    with self._lock:
                        self.status, self._status_new = report, True
            stop.wait(1.0)

    def step(self) -> None:
        """One round: decode what came in, forward it, draw the picture, refresh the page."""
        batch: list[tuple[str, bytes]] = []
        while self._queue:
            batch.append(self._queue.popleft())
        with self._lock:
            batch += self._telemetry.items()
            self._telemetry = {}
            status = self.status if self._status_new else None
            self._status_new = False
        outs: list[Out] = []
        for key, payload in batch:
            try:
                msg = codec.decode(payload)
            except codec.WireError:
                self.rejected += 1
                continue
            outs += self.bridge.accept(key, msg)
        if status is not None:
            outs.append(self.bridge.status(status))
        picture = self.bridge.picture
        tick = picture.complete_tick() if picture is not None and self.bridge.lockstep else None
        if picture is not None and (tick is not None or not self.bridge.lockstep):  # lockstep: once a tick is in
            boats, scene = self.bridge.scene(tick)
            outs += scene
            t = tick * self.bridge.period if tick is not None else self.bridge.now_s()
            self.picture_json = json.dumps(picture.snapshot(boats, t, self.status, self.bridge.contacts)).encode()
        self._publish(outs)
        if time.monotonic() - self._formation_sent >= FORMATION_EVERY_S:
            self._send_formation()

    def run(self, stop: threading.Event) -> None:
        poller = threading.Thread(target=self._poll_status, args=(stop,), daemon=True)
        poller.start()
        try:
            while not stop.wait(1.0 / self.rate_hz):
                self.step()
        finally:
            self._declared.close()
            self.http.shutdown()
            self.http.server_close()
            self.server.stop()
            poller.join(timeout=2.5)
            print(f"view stopped: {self.forwarded} messages forwarded, {self.rejected} rejected", file=sys.stderr)
