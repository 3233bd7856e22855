"""Shared fixtures."""

from __future__ import annotations

import pytest

from vessel.model.params import VesselParams, paper_boat


@pytest.fixture(scope="session")
def boat() -> VesselParams:
    return paper_boat()
