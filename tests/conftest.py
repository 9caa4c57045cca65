"""Fixtures shared by every test package: free ports and real processes on loopback."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.processes import Service, Services, free_endpoint


@pytest.fixture
def endpoint() -> str:
    """A `tcp/127.0.0.1:<port>` endpoint on a port that is free right now."""
    return free_endpoint()


@pytest.fixture
def services(tmp_path: Path) -> Iterator[Services]:
    """Start real processes with `services.start(...)`; all are stopped at teardown."""
    started = Services(tmp_path)
    try:
        yield started
    finally:
        started.close()


@pytest.fixture
def router(services: Services) -> tuple[Service, str]:
    """A real Zenoh router process on a free port: (service, endpoint)."""
    return services.router()
