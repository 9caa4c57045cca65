"""The standalone live view on a secured router: the watcher's credentials let it in, none
keep it out (one line, exit status 2)."""

from __future__ import annotations

import json
import urllib.request

import pytest

from bus.acl import WATCHER
from tests.security.conftest import MATCH, Secured
from tests.support.processes import PYTHON, Services

pytestmark = pytest.mark.integration


def _watch(services: Services, secured: Secured, *extra: str) -> list[str]:
    return [
        PYTHON, "-m", "launcher", "watch", "--router", secured.endpoint, "--match", MATCH,
        "--http", "127.0.0.1:0", "--connect-timeout", "1", *extra,
    ]  # fmt: skip


@pytest.mark.timeout(60)
def test_the_watch_command_joins_a_secured_match_with_the_watchers_credentials(
    services: Services, secured: Secured
) -> None:
    credentials = str(secured.secrets.credentials[WATCHER])
    watch = services.start("watch", _watch(services, secured, "--credentials", credentials))
    url = watch.wait_for(r"^watch: (http://127\.0\.0\.1:\d+/) \(match sec on ")[1]
    with urllib.request.urlopen(url + "state", timeout=10) as answer:
        assert json.loads(answer.read())["match"] == MATCH
    assert watch.stop() == 0


@pytest.mark.timeout(60)
def test_the_watch_command_without_credentials_is_refused_in_one_line(
    services: Services, secured: Secured
) -> None:
    watch = services.start("watch", _watch(services, secured))
    assert watch.wait(timeout=30) == 2
    lines = watch.stderr().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cbrsoccer watch: cannot connect to the router")
