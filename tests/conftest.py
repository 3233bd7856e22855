"""Shared fixtures, and each parallel test worker's own share of the loopback ports."""

from __future__ import annotations

import os

import pytest

from swarm.runtime.processes import PORT_SHARE_ENV
from vessel.model.params import VesselParams, paper_boat


def pytest_configure(config: pytest.Config) -> None:
    """Under `pytest -n N` (pytest-xdist) worker gwK, and every process it starts, takes only the
    ports p with p % N == K: two workers never hand out the same port between a test's `free_port`
    and its router's listen (swarm/runtime/processes.py, `_free`)."""
    worker, count = os.environ.get("PYTEST_XDIST_WORKER", ""), os.environ.get("PYTEST_XDIST_WORKER_COUNT", "")
    if worker.startswith("gw") and worker[2:].isdigit() and count.isdigit():
        os.environ[PORT_SHARE_ENV] = f"{int(worker[2:])}/{count}"


@pytest.fixture(scope="session")
def boat() -> VesselParams:
    return paper_boat()
