"""`swarm hw`: tools for a person at the dock.

    swarm hw ssc set --port P --protocol maestro|minissc --rpm N --rudder-deg A [--seconds S]
        send that command (eq 1-2 pulse widths), keep it alive, neutral on exit (Ctrl-C or S)
    swarm hw ssc sweep --port P [--period-s T] [--cycles C]
        motor stopped, the rudder moved slowly from centre to one limit, the other, and back
    swarm hw nav monitor --port P | --udp HOST:PORT [--ins] --origin LAT,LON [--seconds S]
        the decoded navigation, live, with what is wrong when there is no solution

    swarm hw trial PLAN -o trial.mcap [--hw boat.toml]
        fly an open-loop trial plan (neutral between legs and on any fault) and record it

Settings not on the command line come from `--hw boat.toml` (default: the paper's boat file).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace

from swarm.commands.hw_common import hardware as _hardware
from swarm.commands.hw_common import origin as _origin
from swarm.commands.hw_common import params as _params
from swarm.commands.hw_common import until_signal as _until_signal
from vessel.errors import InputError
from vessel.hw.config import HardwareConfig


def _card_config(args: argparse.Namespace) -> HardwareConfig:
    hw = _hardware(args)
    card = replace(hw.card, port=args.port, **({"protocol": args.protocol} if args.protocol else {}),
                   switch=replace(hw.card.switch, source="none"))
    return replace(hw, card=card)


def _open_card(args: argparse.Namespace) -> object:
    from vessel.hw.ssc import ServoCard

    hw = _card_config(args)
    params = _params(args)
    card = ServoCard(hw.card, params.max_rps, params.rudder_limit_rad,
                     on_event=lambda level, code, text: print(f"{level}: {text}", file=sys.stderr))
    if not card.start(wait_s=2.0):
        problem = card.problem or f"servo card {hw.card.port} cannot be opened"
        card.stop()
        raise InputError(problem)
    return card


def run_ssc_set(args: argparse.Namespace) -> int:
    from vessel.hw.ssc import ServoCard

    if not (math.isfinite(args.rpm) and math.isfinite(args.rudder_deg)):
        raise InputError("--rpm and --rudder-deg must be finite numbers")
    card = _open_card(args)
    assert isinstance(card, ServoCard)
    with _until_signal() as stop:
        try:
            p = card.command(args.rpm / 60.0, math.radians(args.rudder_deg))
            note = " (clamped to the boat's range)" if p.clamped else ""
            print(f"motor {p.motor_us:.2f} us, rudder {p.rudder_us:.2f} us{note}; "
                  f"{'Ctrl-C' if args.seconds is None else f'{args.seconds:g} s'} to neutral", file=sys.stderr)
            end = math.inf if args.seconds is None else time.monotonic() + args.seconds
            while not stop.is_set() and time.monotonic() < end:
                # repeated well within the card's command timeout, which would otherwise go neutral
                stop.wait(min(0.1, max(0.0, end - time.monotonic())))
                if not stop.is_set() and time.monotonic() < end:
                    card.command(args.rpm / 60.0, math.radians(args.rudder_deg))
        finally:
            card.stop()
    print("neutral: motor stopped, rudder centred", file=sys.stderr)
    return 0


def run_ssc_sweep(args: argparse.Namespace) -> int:
    from vessel.hw.ssc import ServoCard

    if not args.period_s > 0:
        raise InputError("--period-s must be positive")
    card = _open_card(args)
    assert isinstance(card, ServoCard)
    limit = card.limit_rad
    with _until_signal() as stop:
        try:
            start = time.monotonic()
            last_print = -math.inf
            while not stop.is_set():
                phase = (time.monotonic() - start) / args.period_s
                if phase >= args.cycles:
                    break
                alpha = limit * math.sin(2.0 * math.pi * phase)  # centre, one limit, the other, centre
                p = card.command(0.0, alpha)
                if time.monotonic() - last_print >= 0.5:
                    last_print = time.monotonic()
                    print(f"rudder {math.degrees(alpha):6.1f} deg  {p.rudder_us:7.2f} us", file=sys.stderr)
                stop.wait(0.02)
        finally:
            card.stop()
    print("neutral: motor stopped, rudder centred", file=sys.stderr)
    return 0


def run_nav_monitor(args: argparse.Namespace) -> int:
    from vessel.hw.nav import NavInput, describe

    hw = _hardware(args)
    if not (math.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise InputError(f"--rate-hz must be a positive number, not {args.rate_hz:g}")
    if args.port is not None and args.udp is not None:
        raise InputError("give one of --port DEVICE or --udp HOST:PORT, not both")
    if args.ins and args.port:
        raise InputError("--ins is for --udp (the INS packet comes over UDP)")
    if args.port is None and args.udp is None:
        if args.hw is None:
            raise InputError("give --hw FILE (its [nav] says where navigation comes from), --port DEVICE or "
                             "--udp HOST:PORT")
        nav_config = replace(hw.nav, baud=args.baud or hw.nav.baud)  # the hardware file's [nav] as it is
    else:
        source = ("ins-udp" if args.ins else "nmea-udp") if args.udp else "nmea-serial"
        nav_config = replace(hw.nav, source=source, udp=args.udp or hw.nav.udp, port=args.port or hw.nav.port,
                             baud=args.baud or hw.nav.baud)
    where = nav_config.port if nav_config.source.endswith("serial") else nav_config.udp
    print(f"navigation: {nav_config.source} on {where}", file=sys.stderr)
    nav = NavInput(nav_config, _origin(args.origin, hw))
    try:
        nav.start()
    except OSError as exc:
        raise InputError(str(exc)) from exc
    with _until_signal() as stop:
        try:
            end = math.inf if args.seconds is None else time.monotonic() + args.seconds
            while not stop.is_set() and time.monotonic() < end:
                solution = nav.solution()
                problem = nav.problem
                line = describe(solution) if solution is not None else f"no solution: {problem}"
                print(f"{line}  [received {nav.received}, rejected {nav.rejected}]", flush=True)
                stop.wait(1.0 / args.rate_hz)
        finally:
            nav.stop()
    return 0


def run_ais_monitor(args: argparse.Namespace) -> int:
    from swarm.roles.ais import AisReceiver
    from vessel.hw.config import parse_host_port

    host, port = parse_host_port(args.udp, "--udp")
    if not (math.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise InputError(f"--rate-hz must be a positive number, not {args.rate_hz:g}")
    origin = _origin(args.origin, _hardware(args))
    try:
        rx = AisReceiver(host, port, origin, alert=lambda level, code, text: print(f"{level}: {code}: {text}",
                                                                               file=sys.stderr, flush=True))
    except OSError as exc:
        raise InputError(f"--udp {args.udp}: cannot listen there ({exc.strerror})") from exc
    print(f"AIS: listening on UDP {host}:{rx.port}", file=sys.stderr, flush=True)
    with _until_signal() as stop:
        try:
            end = math.inf if args.seconds is None else time.monotonic() + args.seconds
            while not stop.is_set() and time.monotonic() < end:
                for c in sorted(rx.contacts(), key=lambda c: c.id):
                    size = f", {c.length_m:g} x {c.beam_m:g} m" if c.length_m is not None else ""
                    print(f"{c.id} {c.name or '-'}: N {c.x:.1f} E {c.y:.1f} m, course {math.degrees(c.course_rad):.0f} "
                          f"deg, {c.speed_mps:.2f} m/s ({c.source}{size}), {time.time() - c.t:.0f} s ago", flush=True)
                print(f"[received {rx.book.received}, not read {rx.book.malformed}]", flush=True)
                stop.wait(1.0 / args.rate_hz)
        finally:
            rx.close()
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    hw = sub.add_parser("hw", help="servo card and navigation tools for the dock")
    hsub = hw.add_subparsers(dest="hw_command", metavar="COMMAND", required=True)
    ssc = hsub.add_parser("ssc", help="the servo switch card")
    ssub = ssc.add_subparsers(dest="ssc_command", metavar="COMMAND", required=True)
    for name, handler, text in (("set", run_ssc_set, "send one command; neutral on exit"),
                                ("sweep", run_ssc_sweep, "move the rudder slowly through its range")):
        p = ssub.add_parser(name, help=text)
        p.add_argument("--port", required=True, help="serial device or pyserial URL of the card")
        p.add_argument("--protocol", choices=("maestro", "minissc"), help="default: the hardware file's")
        p.add_argument("--hw", metavar="FILE", help="hardware file (default: the paper's boat)")
        p.add_argument("--params", metavar="FILE", help="vessel parameter file (speed and rudder limits)")
        if name == "set":
            p.add_argument("--rpm", type=float, required=True, help="propeller speed [rev/min]")
            p.add_argument("--rudder-deg", type=float, required=True, help="propeller angle [deg]")
            p.add_argument("--seconds", type=float, help="hold this long, then neutral (default: until Ctrl-C)")
        else:
            p.add_argument("--period-s", type=float, default=10.0, help="one sweep [s] (default 10)")
            p.add_argument("--cycles", type=float, default=1.0, help="how many sweeps (default 1)")
        p.set_defaults(handler=handler)
    nav = hsub.add_parser("nav", help="the navigation input")
    nsub = nav.add_subparsers(dest="nav_command", metavar="COMMAND", required=True)
    mon = nsub.add_parser("monitor", help="print the decoded navigation, live")
    mon.add_argument("--port", help="serial device with NMEA 0183 (default: the hardware file's [nav])")
    mon.add_argument("--udp", metavar="HOST:PORT", help="listen for NMEA (or --ins packets) on this address")
    mon.add_argument("--ins", action="store_true", help="the UDP datagrams are INS state packets")
    mon.add_argument("--baud", type=int, help="serial speed (default: the hardware file's)")
    mon.add_argument("--origin", metavar="LAT,LON[,ALT]", help="origin of the local frame")
    mon.add_argument("--hw", metavar="FILE", help="hardware file (default: the paper's boat)")
    mon.add_argument("--rate-hz", type=float, default=2.0, help="lines per second (default 2)")
    mon.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    mon.set_defaults(handler=run_nav_monitor)
    ais = hsub.add_parser("ais", help="other craft from an AIS receiver")
    asub = ais.add_subparsers(dest="ais_command", metavar="COMMAND", required=True)
    amon = asub.add_parser("monitor", help="print the contacts AIS sentences over UDP give, live")
    amon.add_argument("--udp", required=True, metavar="HOST:PORT", help="listen for AIVDM sentences on this address")
    amon.add_argument("--origin", metavar="LAT,LON[,ALT]", help="origin of the local frame")
    amon.add_argument("--hw", metavar="FILE", help="hardware file (its nav.origin, where --origin is not given)")
    amon.add_argument("--rate-hz", type=float, default=1.0, help="tables per second (default 1)")
    amon.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    amon.set_defaults(handler=run_ais_monitor)
    from swarm.commands.hw_trial import register as register_trial

    register_trial(hsub)
