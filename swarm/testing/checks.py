"""Assertions on what a fleet or a node did, each failing with a sentence that names who and by how much."""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from typing import Any

from swarm.testing.kit import CoreHarness, FleetRun


def assert_formation_held(run: FleetRun, rms_m: float = 0.10, after_s: float = 30.0,
                          vessels: Iterable[str] | None = None) -> dict[str, float]:
    """Every vessel's control point within `rms_m` rms of its desired point from `after_s` on;
    the rms of each [m]."""
    import numpy as np

    got: dict[str, float] = {}
    for vid in vessels if vessels is not None else sorted(v for v in run.series if "error" in run.series[v]):
        s = run.series[vid]
        error = np.asarray(s["error"])[np.asarray(s["t"]) >= after_s]
        if error.size == 0 or not np.isfinite(error).all():
            raise AssertionError(f"{vid} has no finite error after {after_s:g} s: it never held a slot")
        got[vid] = float(np.sqrt(np.mean(error**2)))
    worst = max(got, key=lambda v: got[v])
    assert got[worst] <= rms_m, (f"{worst} flew {got[worst]:.3f} m rms off its slot after {after_s:g} s "
                                 f"(limit {rms_m:g} m)")
    return got


def assert_separation(run: FleetRun, min_m: float) -> float:
    """No two hulls (CG to CG) closer than `min_m` at any sample; the closest approach [m]."""
    import numpy as np

    ids = sorted(v for v in run.series if "x" in run.series[v])
    closest, pair, when = float("inf"), ("", ""), 0.0
    for a, b in itertools.combinations(ids, 2):
        sa, sb = run.series[a], run.series[b]
        d = np.hypot(np.asarray(sa["x"]) - sb["x"], np.asarray(sa["y"]) - sb["y"])
        k = int(np.argmin(d))
        if d[k] < closest:
            closest, pair, when = float(d[k]), (a, b), float(sa["t"][k])
    assert closest >= min_m, f"{pair[0]} and {pair[1]} came {closest:.2f} m apart at {when:.1f} s (minimum {min_m:g} m)"
    return closest


def assert_no_alert(source: CoreHarness | Iterable[Any], code: str) -> None:
    """No alert of `code` (`leader.stale`, `formation.error`, ...) among a node's alerts."""
    alerts = source.alerts() if isinstance(source, CoreHarness) else list(source)
    raised = [a for a in alerts if a.code == code]
    assert not raised, f"{len(raised)} {code} alert(s), the first: {raised[0].text}"
