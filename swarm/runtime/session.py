"""Zenoh session configuration from command-line options or a zenoh config file.

Defaults are safe on one machine: peer mode, multicast scouting off, loopback endpoints, scouting
delay 50 ms (ZENOH_NOTES.md: without it, opens stall about 500 ms in a quarter of cases). A field
deployment on a Wi-Fi mesh passes its own endpoints, turns multicast scouting on, or hands over a
zenoh config file (TLS, user/password, access control: see the zenoh documentation for the keys).
Sessions are closed by their owners on every path out (ZENOH_NOTES.md: an open session with
callbacks hangs the interpreter at exit).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TypeVar

import zenoh

from swarm.wire.codec import MAX_PAYLOAD
from vessel.errors import InputError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
# A peer needs an endpoint of its own: with `listen/endpoints: []` a peer behind a router received
# nothing here (measured with eclipse-zenoh 1.10.2), so peers listen on a free loopback port.
DEFAULT_LISTEN = ("tcp/127.0.0.1:0",)
MODES = ("peer", "client", "router")
# The largest message a session reassembles from fragments [bytes] (zenoh's
# transport/link/rx/max_message_size, default 1 GiB): twice the codec's limit, so that every valid
# message passes and a huge put is dropped by zenoh as it arrives, before it fills memory.
MAX_MESSAGE_BYTES = 2 * MAX_PAYLOAD
# zenoh's Rust runtime, unless the user set ZENOH_RUNTIME: every pool handed over to one pool of one
# worker thread. A swarm process moves a few hundred small samples a second, and fewer threads
# mean fewer wake-ups: measured here with eclipse-zenoh 1.10.2, the CPU a subscriber spends per
# delivered sample fell from about 100 us to about 57 us and the loopback round trip from 0.30 to
# 0.16 ms (docs/performance.md). The variable is read when zenoh first starts its runtime.
LEAN_RUNTIME = ("(rx: (handover: app), acc: (handover: app), tx: (handover: app), net: (handover: app), "
                "app: (worker_threads: 1))")
# A node's link buffers, unless a config file sets them: zenoh's batches and read buffers are 64 KiB
# for every link, and a peer keeps one link to every other peer of the fleet. Swarm messages are a
# few hundred bytes (a larger one is fragmented, as before), so 8 KiB batches hold a tick's traffic
# to one peer. Each priority's send queue keeps the bytes it had (2 batches of 64 KiB: 16 of 8 KiB,
# allocated only when a burst needs them), so that no more samples are dropped under congestion
# than before. Shared memory is off: it only carried messages over 3 KiB between processes of one
# host. Measured with eclipse-zenoh 1.10.2, 31 meshed peers at 20 Hz: resident memory per process
# 58.4 to 53.8 MB (docs/performance.md).
LINK_BUFFER_BYTES = 8192
_PRIORITIES = ("control", "real_time", "interactive_high", "interactive_low", "data_high", "data", "data_low",
               "background")
LEAN_LINKS = {"transport/link/tx/batch_size": LINK_BUFFER_BYTES,
              "transport/link/rx/buffer_size": LINK_BUFFER_BYTES,
              "transport/link/tx/queue/size": {p: 2 * 65536 // LINK_BUFFER_BYTES for p in _PRIORITIES},
              "transport/shared_memory/enabled": False}


@dataclass(frozen=True, slots=True)
class SessionOptions:
    """How to open a session. A field left at None is not set: without a config file it takes the
    default of this machine (peer, DEFAULT_LISTEN, DEFAULT_ENDPOINT, no multicast, 50 ms scouting
    delay, no timestamps, the link buffers of LEAN_LINKS); with a config file the file's own value
    is kept. Only what is set here (on the command line) overrides the file."""

    mode: str | None = None
    listen: tuple[str, ...] | None = None
    connect: tuple[str, ...] | None = None
    multicast_scouting: bool | None = None
    scouting_delay_ms: int | None = None
    timestamps: bool | None = None
    config_file: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def settings(self) -> dict[str, Any]:
        """The keys this puts over the config: every default without a file, only what is set with one."""
        chosen: dict[str, Any] = {
            "mode": self.mode,
            "listen/endpoints": None if self.listen is None else list(self.listen),
            "connect/endpoints": None if self.connect is None else list(self.connect),
            "scouting/multicast/enabled": self.multicast_scouting,
            "scouting/delay": self.scouting_delay_ms,
            "timestamping/enabled": self.timestamps,
        }
        if not self.config_file:
            defaults = {"mode": "peer", "listen/endpoints": list(DEFAULT_LISTEN),
                        "connect/endpoints": [DEFAULT_ENDPOINT], "scouting/multicast/enabled": False,
                        "scouting/delay": 50, "timestamping/enabled": False}
            chosen = {k: defaults[k] if v is None else v for k, v in chosen.items()} | LEAN_LINKS
        # The transport's bound on a reassembled message is part of the wire contract (the codec's
        # own limit is checked only after reassembly), so it is set over a config file as well.
        chosen["transport/link/rx/max_message_size"] = MAX_MESSAGE_BYTES
        return {**{k: v for k, v in chosen.items() if v is not None}, **self.extra}

    def config(self) -> zenoh.Config:
        """The zenoh Config: the file (if any) first, then what is set here on top."""
        if self.config_file:
            path = Path(self.config_file)
            if not path.is_file():
                raise InputError(f"zenoh config file '{path}' does not exist")
            try:
                conf = zenoh.Config.from_file(str(path))
            except Exception as exc:
                raise InputError(f"zenoh config file '{path}' cannot be used: {exc}") from exc
        else:
            conf = zenoh.Config()
        for key, value in self.settings().items():
            try:
                conf.insert_json5(key, json.dumps(value))
            except Exception as exc:
                raise InputError(f"zenoh option {key} = {value!r} is refused: {exc}") from exc
        if self.config_file:
            _refuse_a_plaintext_default(conf, self.config_file)
        return conf

    def open(self) -> zenoh.Session:
        os.environ.setdefault("ZENOH_RUNTIME", LEAN_RUNTIME)
        zenoh.init_log_from_env_or("error")
        try:
            return zenoh.open(self.config())
        except zenoh.ZError as exc:
            raise InputError(f"cannot open a zenoh session ({self.describe()}): {exc}") from exc

    def describe(self) -> str:
        chosen = self.settings()
        source = f"config file {self.config_file}" if self.config_file else "the defaults"

        def shown(key: str) -> str:
            return str(chosen[key] or "none") if key in chosen else f"as in {source}"

        return (f"mode {chosen.get('mode', 'as in ' + source)}, listen {shown('listen/endpoints')}, "
                f"connect {shown('connect/endpoints')}")


def _refuse_a_plaintext_default(conf: zenoh.Config, path: str) -> None:
    """A config file that sets up TLS but leaves `listen/endpoints` to zenoh would also get zenoh's
    default listener, plaintext TCP on every interface (`tcp/[::]:0` for a peer): refused."""
    def value(key: str) -> Any:
        return json.loads(conf.get_json(key))

    tls = any(value(f"transport/link/tls/root_ca_certificate{x}") for x in ("", "_base64"))
    listen, mode = value("listen/endpoints"), value("mode") or "peer"
    if tls and isinstance(listen, dict) and listen.get(mode) and not value("transport/link/protocols"):
        raise InputError(f"zenoh config file '{path}' sets up TLS but no listen/endpoints, so zenoh would also listen "
                         f"in plaintext on {', '.join(listen[mode])}: set listen/endpoints (such as "
                         "[\"tls/HOST:PORT\"], or [] for none)")


def direct(callback: Any) -> Any:
    """A subscriber callback run on zenoh's own thread (no hand-over to a Python thread). For
    callbacks that only decode, store and set an event: they must not block or call zenoh."""
    return zenoh.handlers.Callback(callback, indirect=False)


def state_publisher(session: zenoh.Session, key: str, lockstep: bool = False) -> zenoh.Publisher:
    """The publisher of a node's states.

    Real time: express and best effort. Express, so that zenoh sends each state as it is put
    instead of holding it for a batch: a state is the message a follower's control waits for, and
    on loopback with eclipse-zenoh 1.10.2 a batched state took 1.2-1.3 times as long as a bare
    sample (p50), an express one 1.00-1.03 times (`bench/bench_zenoh.py`, docs/performance.md).
    Best effort, as a state is replaced by the next one a period later: on TCP (every link of a
    plain or site fleet) that changes nothing; on a UDP link zenoh lets a lost state go instead of
    holding later ones behind it (the link emulator's `--zenoh-udp` loses exactly these). Dropped,
    not blocking, when a link is congested: a follower that cannot keep up must not hold up its
    leader.
    Lockstep: batched, reliable and blocking, as every lockstep message is: each state is awaited,
    and a virtual leader puts its 20 states ahead in a burst, which as express samples (a batch
    each) would overflow the send queue and be dropped."""
    if lockstep:
        return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    return session.declare_publisher(key, express=True, reliability=zenoh.Reliability.BEST_EFFORT)


class Undeclarable(Protocol):
    def undeclare(self) -> None: ...


T = TypeVar("T", bound=Undeclarable)


class Declared:
    """What one process role declared on its session (publishers, subscribers, queryables, tokens),
    undeclared together, newest first, by `close` or at the end of a `with` block. A session closed
    first has undeclared them already: what it refuses then is let go."""

    def __init__(self) -> None:
        self._items: list[Undeclarable] = []

    def add(self, item: T) -> T:
        self._items.append(item)
        return item

    def close(self) -> None:
        items, self._items = self._items, []
        for item in reversed(items):
            with contextlib.suppress(Exception):
                item.undeclare()

    def __enter__(self) -> Declared:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_for_tokens(session: zenoh.Session, token_keys: list[str], stop: Any, timeout_s: float = 30.0) -> bool:
    """Block until every liveliness token in `token_keys` is seen (or `stop` is set, or the timeout).

    A peer's subscriptions travel ahead of its token on every link, so once its token has arrived
    here its subscriptions have too: the first sample published to it afterwards is not lost."""
    return set(token_keys) <= tokens_seen(session, token_keys, stop, timeout_s)


def tokens_seen(session: zenoh.Session, token_keys: list[str], stop: Any, timeout_s: float) -> set[str]:
    """The tokens of `token_keys` seen once all are, or `stop` is set, or `timeout_s` has passed
    (a token that does not come within it is taken as absent)."""
    import threading
    import time

    seen: set[str] = set()
    event = threading.Event()

    def on_token(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            seen.add(str(sample.key_expr))
            event.set()

    with Declared() as declared:
        for k in token_keys:
            declared.add(session.liveliness().declare_subscriber(k, on_token, history=True))
        deadline = time.monotonic() + timeout_s
        while not set(token_keys) <= seen and time.monotonic() < deadline and not stop.is_set():
            event.wait(0.05)
            event.clear()
        return set(seen)


def add_zenoh_arguments(parser: argparse.ArgumentParser,
                        listen_default: tuple[str, ...] = DEFAULT_LISTEN) -> None:
    group = parser.add_argument_group("zenoh")
    group.add_argument("--zenoh-mode", choices=MODES, help="session mode (default peer, or the config file's)")
    listen_text = ", ".join(listen_default) or "none"
    group.add_argument("--listen", action="append", metavar="ENDPOINT",
                       help=f"endpoint to listen on (repeatable; default {listen_text})")
    group.add_argument("--connect", action="append", metavar="ENDPOINT",
                       help=f"endpoint to connect to (repeatable; default {DEFAULT_ENDPOINT}, "
                       "or $SWARM_CONNECT)")
    group.add_argument("--multicast-scouting", action="store_true", default=None,
                       help="find peers by multicast (off by default: loopback and tests)")
    group.add_argument("--zenoh-config", metavar="FILE",
                       help="a zenoh config file (json5, such as a site's); its settings are kept except those "
                       "given here on the command line, and $SWARM_CONNECT is not read")
    parser.set_defaults(_listen_default=listen_default)


def options_from_args(args: argparse.Namespace) -> SessionOptions:
    """Session options from the command line: what it sets, over the config file if one is given,
    else over the defaults ($SWARM_CONNECT, then DEFAULT_ENDPOINT, for connect)."""
    connect = args.connect
    listen = args.listen
    if args.zenoh_config is None:
        if connect is None:
            env = os.environ.get("SWARM_CONNECT")
            connect = env.split(",") if env else [DEFAULT_ENDPOINT]
        if listen is None:
            listen = list(args._listen_default)
    return SessionOptions(mode=args.zenoh_mode, listen=None if listen is None else tuple(listen),
                          connect=None if connect is None else tuple(connect),
                          multicast_scouting=args.multicast_scouting, config_file=args.zenoh_config)


def zenoh_arguments(options: SessionOptions) -> list[str]:
    """The command-line options that give a program `options` (the inverse of `options_from_args`
    for what the command line carries): the config file, each listen and connect endpoint, the
    mode, multicast scouting. A field the command line has no option for is refused (ValueError)."""
    if options.scouting_delay_ms is not None or options.timestamps is not None or options.extra:
        raise ValueError(f"no command-line option carries the scouting delay, timestamps or extra keys: {options}")
    out = ["--zenoh-config", options.config_file] if options.config_file else []
    out += [x for endpoint in options.listen or () for x in ("--listen", endpoint)]
    out += [x for endpoint in options.connect or () for x in ("--connect", endpoint)]
    out += ["--zenoh-mode", options.mode] if options.mode is not None else []
    return out + (["--multicast-scouting"] if options.multicast_scouting else [])


def router_options(args: argparse.Namespace) -> SessionOptions:
    """The router's session: a router whatever its config file says of the mode (a file that sets
    none would make it a peer, zenoh's default), unless --as-peer or --zenoh-mode says otherwise."""
    options = options_from_args(args)
    mode = "peer" if args.as_peer else args.zenoh_mode or "router"
    connect = tuple(args.connect) if args.connect is not None else (None if options.config_file else ())
    return SessionOptions(mode=mode, listen=options.listen, connect=connect,
                          multicast_scouting=options.multicast_scouting, config_file=options.config_file)
