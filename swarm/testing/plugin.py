"""The kit as pytest fixtures (entry point `pytest11`: pytest loads this wherever the project is
installed). `zenoh_hub`: a `ZenohHub`, closed after the test. `core_harness(formation, vessel_id)`:
a `CoreHarness` of a formation file or `Formation`, shut down after the test. `lockstep_fleet(path,
duration_s=None)`: the fleet flown in lockstep into the test's own temporary folder."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from formation_config.fileformat import load_formation
from formation_config.model import Formation
from swarm.testing.kit import CoreHarness, FleetRun, ZenohHub
from swarm.testing.kit import lockstep_fleet as _lockstep_fleet


@pytest.fixture()
def zenoh_hub() -> Iterator[ZenohHub]:
    hub = ZenohHub()
    try:
        yield hub
    finally:
        hub.close()


@pytest.fixture()
def core_harness() -> Iterator[Callable[..., CoreHarness]]:
    made: list[CoreHarness] = []

    def make(formation: str | Path | Formation, vessel_id: str, **kwargs: Any) -> CoreHarness:
        f = formation if isinstance(formation, Formation) else load_formation(formation)
        made.append(CoreHarness(f, vessel_id, **kwargs))
        return made[-1]

    yield make
    for harness in made:
        harness.close()


@pytest.fixture()
def lockstep_fleet(tmp_path: Path) -> Callable[..., FleetRun]:
    count = iter(range(1_000_000))

    def fly(path: str | Path, duration_s: float | None = None, **kwargs: Any) -> FleetRun:
        return _lockstep_fleet(path, tmp_path / f"fleet-{next(count)}", duration_s, **kwargs)

    return fly
