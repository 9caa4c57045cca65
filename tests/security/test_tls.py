"""Mutual TLS between hosts: `cbrsoccer certs`' files on a real router listening on tls/."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
import zenoh

from bus import codec
from bus.acl import WATCHER, Roster
from bus.errors import TransportError
from bus.messages import TrialControl
from launcher.certs import client_tls, make_certificates, router_flags
from tests.security.conftest import MATCH, Heard, K, Session
from tests.support.processes import Services, free_port

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]


@pytest.fixture
def pki(tmp_path: Path) -> tuple[Path, Path]:
    """The match's certificates, and another CA's (same names) beside them."""
    ours, theirs = tmp_path / "ours", tmp_path / "theirs"
    make_certificates(ours, Roster(MATCH))
    make_certificates(theirs, Roster(MATCH))
    return ours, theirs


@pytest.fixture
def tls_router(services: Services, pki: tuple[Path, Path]) -> str:
    ours, _ = pki
    endpoint = f"tls/127.0.0.1:{free_port()}"
    services.router(endpoint, security=router_flags(ours))
    return endpoint


def test_a_certificate_from_another_ca_is_refused(tls_router: str, pki: tuple[Path, Path]) -> None:
    ours, theirs = pki
    # Their defender's certificate, trusting our CA for the router: the router refuses it.
    stranger = client_tls(theirs, "defend-1", ca=ours / "ca.pem")
    with pytest.raises(TransportError, match=r"Unable to connect to any of"):
        Session(tls_router, stranger)
    # Our own certificate, but checking the router against their CA: the client refuses.
    with pytest.raises(TransportError, match=r"Unable to connect to any of"):
        Session(tls_router, client_tls(ours, "defend-1", ca=theirs / "ca.pem"))


async def test_a_certificate_s_name_is_its_identity_in_the_acl(
    tls_router: str, pki: tuple[Path, Path]
) -> None:
    ours, _ = pki
    watcher = Session(tls_router, client_tls(ours, WATCHER))
    defender = Session(tls_router, client_tls(ours, "defend-1"))
    try:
        heard = Heard(watcher.session, K.everything, asyncio.get_running_loop())
        defender.token(K.alive("defend", 1, "tls"))
        await heard.until(K.alive("defend", 1, "tls"))
        defender.put(K.referee_control, codec.encode(TrialControl("referee", 0.0, "stop", 1)))
        defender.put(K.belief("defend", 1), b"marker")
        got = await heard.until(K.belief("defend", 1))
        assert got == [K.alive("defend", 1, "tls"), K.belief("defend", 1)]
    finally:
        defender.close()
        watcher.close()


def test_the_zenohd_configuration_is_one_zenoh_reads(pki: tuple[Path, Path]) -> None:
    ours, _ = pki
    config = zenoh.Config.from_file(str(ours / "zenohd.json5"))
    assert json.loads(config.get_json("listen/endpoints")) == ["tls/0.0.0.0:7447"]
    assert json.loads(config.get_json("transport/link/tls/enable_mtls")) is True
    assert json.loads(config.get_json("access_control/default_permission")) == "deny"
    waits = json.loads(config.get_json("transport/link/tx/queue/congestion_control"))
    assert waits["block"]["wait_before_close"] == 20_000
    assert waits["drop"]["wait_before_drop"] == 1_000
    acl = json.loads((ours / "acl.json").read_text())
    assert acl["subjects"][0] == {"id": "sim", "cert_common_names": ["sim"]}
