"""What a link does, as `--link "delay=100ms,jitter=50ms,loss=20%,..."` writes it: `LinkSpec` and
its parser (the link emulator, `sim_harness.linkemu`, and the launcher's `--link` read it)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from vessel.errors import InputError

UNITS_S = {"us": 1e-6, "ms": 1e-3, "s": 1.0}
UNITS_BPS = {"bit": 1.0, "kbit": 1e3, "mbit": 1e6, "bps": 8.0, "kbps": 8e3, "mbps": 8e6}
KEYS = ("delay", "jitter", "loss", "rate", "queue", "rto", "cut", "over")
CARRIERS = ("udp", "tcp")  # what a node behind the link opens its zenoh session on (`over=`)


@dataclass(frozen=True, slots=True)
class LinkSpec:
    """What a link does to what goes through it, each way: delay and jitter [s] (uniform over
    delay +- jitter), loss (0-1, datagrams only), rate [bit/s] (0: unlimited), queue [s] (the
    longest a datagram waits for the rate), partitions (start [s] after the start, duration [s]),
    and the carrier of a zenoh session behind it (`over`: "udp", where states can be lost, or
    "tcp", where every loss is a retransmission)."""

    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    rate_bps: float = 0.0
    queue_s: float = 1.0
    rto_s: float = 0.2
    partitions: tuple[tuple[float, float], ...] = ()
    over: str = "udp"

    def describe(self) -> str:
        """The settings as `parse_link` reads them back (every key, so that a child gets all of them)."""
        def n(x: float) -> str:
            return f"{x:.6f}".rstrip("0").rstrip(".")

        parts = [f"delay={n(self.delay_s * 1e3)}ms", f"jitter={n(self.jitter_s * 1e3)}ms",
                 f"loss={n(self.loss * 100)}%", f"rate={n(self.rate_bps)}bit", f"queue={n(self.queue_s * 1e3)}ms",
                 f"rto={n(self.rto_s * 1e3)}ms"]
        parts += [f"cut={n(a)}s+{n(d)}s" for a, d in self.partitions]
        return ",".join([*parts, f"over={self.over}"])


def _amount(text: str, units: dict[str, float], what: str, default_unit: str) -> float:
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([a-zA-Z]*)\s*", text)
    unit = (m.group(2).lower() if m else "") or default_unit
    if m is None or unit not in units:
        raise InputError(f"{what} '{text}' is not a number with one of the units {', '.join(units)}")
    return float(m.group(1)) * units[unit]


def parse_link(text: str) -> LinkSpec:
    """`delay=100ms,jitter=50ms,loss=20%,rate=1mbit,queue=1s,cut=10s+5s,over=udp` (every key optional)."""
    values: dict[str, float] = {}
    over = "udp"
    cuts: list[tuple[float, float]] = []
    for item in filter(None, (x.strip() for x in text.split(","))):
        key, sep, value = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in KEYS:
            raise InputError(f"link setting '{item}' is not one of {', '.join(k + '=...' for k in KEYS)}")
        if key == "loss":
            number = value.strip().removesuffix("%")
            try:
                loss = float(number) / (100.0 if value.strip().endswith("%") else 1.0)
            except ValueError:
                raise InputError(f"link loss '{value}' is not a number or a percentage") from None
            if not 0.0 <= loss < 1.0:
                raise InputError(f"link loss '{value}' must be at least 0 and below 100%")
            values["loss"] = loss
        elif key == "rate":
            values["rate"] = _amount(value, UNITS_BPS, "link rate", "bit")
        elif key == "over":
            over = value.strip().lower()
            if over not in CARRIERS:
                raise InputError(f"link over '{value}' is not one of {', '.join(CARRIERS)}")
        elif key == "cut":
            at, plus, duration = value.partition("+")
            if not plus:
                raise InputError(f"link cut '{value}' is not START+DURATION (for example 10s+5s)")
            cuts.append((_amount(at, UNITS_S, "cut start", "s"), _amount(duration, UNITS_S, "cut duration", "s")))
        else:
            values[key] = _amount(value, UNITS_S, f"link {key}", "ms")
    spec = LinkSpec(values.get("delay", 0.0), values.get("jitter", 0.0), values.get("loss", 0.0),
                    values.get("rate", 0.0), values.get("queue", 1.0), values.get("rto", 0.2), tuple(cuts), over)
    if spec.jitter_s > spec.delay_s:
        raise InputError(f"link jitter {spec.jitter_s * 1e3:g} ms is larger than its delay {spec.delay_s * 1e3:g} ms")
    return spec
