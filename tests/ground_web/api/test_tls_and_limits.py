"""TLS (https and wss with a pinned CA) and the connection limits, over real sockets on 127.0.0.1."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
import ssl
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from ground_web.serve import http_options
from onboard_daemon.adapters.ground_link import GroundLink, tls_context
from onboard_daemon.settings import DaemonSettings
from shared.messages import Ack, AckOf, AckResult, Command, Hello, Mission
from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground, make_settings
from tests.support.tls import Pki, make_pki


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Pki:
    return make_pki(tmp_path_factory.mktemp("pki"))


@pytest.fixture(scope="module")
def other_pki(tmp_path_factory: pytest.TempPathFactory) -> Pki:
    return make_pki(tmp_path_factory.mktemp("other-pki"), name="Someone else's CA")


@pytest.fixture
def tls_ground(tmp_path: Path, pki: Pki) -> Iterator[Ground]:
    options = http_options(tls_cert=pki.server_cert, tls_key=pki.server_key)
    ground = Ground(tmp_path, make_settings(tmp_path), server_options=options)
    ground.start()
    yield ground
    ground.stop()


def _hello() -> Hello:
    return Hello(vehicle_id="uav1", token=VEHICLE_TOKEN, software_version="tls-test", state="idle")


def _handle(body: Mission | Command) -> Ack:
    ref = body.mission_id if isinstance(body, Mission) else body.command_id
    kind = AckOf.MISSION if isinstance(body, Mission) else AckOf.COMMAND
    version = body.version if isinstance(body, Mission) else None
    return Ack(of_type=kind, ref_id=ref, version=version, result=AckResult.ACCEPTED)


async def _run_link(link: GroundLink, until: object, tries: int = 200) -> None:
    task = asyncio.create_task(link.run())
    try:
        for _ in range(tries):  # bounded: at most 200 polls 50 ms apart
            if until():  # type: ignore[operator]
                return
            await asyncio.sleep(0.05)
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


def test_https_answers_with_the_pinned_ca_and_fails_with_another(
    tls_ground: Ground, pki: Pki, other_pki: Pki
) -> None:
    url = f"https://127.0.0.1:{tls_ground.port}/healthz"
    trusted = ssl.create_default_context(cafile=str(pki.ca_cert))
    response = httpx.get(url, verify=trusted, trust_env=False)
    assert response.status_code == 200 and response.json()["status"] == "ok"
    with pytest.raises(httpx.ConnectError, match="CERTIFICATE_VERIFY_FAILED"):
        httpx.get(url, verify=ssl.create_default_context(cafile=str(other_pki.ca_cert)))
    with pytest.raises(httpx.RemoteProtocolError):  # plain http to the TLS port
        httpx.get(f"http://127.0.0.1:{tls_ground.port}/healthz", trust_env=False)


async def test_wss_link_works_with_the_pinned_ca(tls_ground: Ground, pki: Pki) -> None:
    url = f"wss://127.0.0.1:{tls_ground.port}/ws/vehicle"
    link = GroundLink(url, _hello, _handle, ssl_context=tls_context(url, pki.ca_cert))
    await _run_link(link, lambda: link.connected)
    assert link.stats.welcomes >= 1 and link.stats.tls_refusals == 0


async def test_wss_link_refuses_a_station_signed_by_another_ca(
    tls_ground: Ground, other_pki: Pki, caplog: pytest.LogCaptureFixture
) -> None:
    url = f"wss://127.0.0.1:{tls_ground.port}/ws/vehicle"
    link = GroundLink(url, _hello, _handle, ssl_context=tls_context(url, other_pki.ca_cert))
    with caplog.at_level(logging.ERROR, logger="onboard_daemon.adapters.ground_link"):
        await _run_link(link, lambda: link.stats.tls_refusals >= 1)
    assert link.stats.tls_refusals >= 1 and link.stats.connects == 0 and not link.connected
    assert any(
        "TLS certificate failed verification" in r.getMessage()
        and "FIELD_DAEMON_GROUND_CA_FILE" in r.getMessage()
        for r in caplog.records
    )
    # Without a pinned CA the system's CAs are used, which do not know this test CA either.
    plain = GroundLink(url, _hello, _handle)
    await _run_link(plain, lambda: plain.stats.tls_refusals >= 1)
    assert plain.stats.tls_refusals >= 1 and plain.stats.welcomes == 0


def test_daemon_setting_needs_wss_and_a_file(tmp_path: Path, pki: Pki) -> None:
    ok = DaemonSettings(ground_url="wss://127.0.0.1:8443/ws/vehicle", ground_ca_file=pki.ca_cert)
    assert ok.ground_ca_file == pki.ca_cert
    with pytest.raises(ValueError, match="is not wss://"):
        DaemonSettings(ground_url="ws://127.0.0.1:8000/ws/vehicle", ground_ca_file=pki.ca_cert)
    with pytest.raises(ValueError, match="is not a file"):
        DaemonSettings(ground_url="wss://h/ws/vehicle", ground_ca_file=tmp_path / "missing.pem")


# -- connection limits --------------------------------------------------------------------------


def _half_sent_request(port: int) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", port), timeout=20)
    sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")  # never finished
    return sock


def _closed_by_server(sock: socket.socket) -> bool:
    try:
        return sock.recv(1024) == b""  # blocks up to the socket's timeout
    except (ConnectionResetError, TimeoutError):
        return False


def test_half_sent_headers_are_closed_after_the_header_timeout(tmp_path: Path) -> None:
    options = http_options(header_timeout_s=0.5)
    ground = Ground(tmp_path, make_settings(tmp_path), server_options=options)
    ground.start()
    try:
        slow = [_half_sent_request(ground.port) for _ in range(20)]
        # A complete request on another connection is answered meanwhile.
        assert ground.client(token=None).get("/healthz").status_code == 200
        assert all(_closed_by_server(s) for s in slow)
        # A keep-alive connection that starts a second request and stalls is closed too.
        with socket.create_connection(("127.0.0.1", ground.port), timeout=20) as sock:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
            first = sock.recv(65536)
            assert first.startswith(b"HTTP/1.1 200")
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
            assert _closed_by_server(sock)
        for s in slow:
            s.close()
    finally:
        ground.stop()


def test_connections_beyond_the_cap_get_503(tmp_path: Path) -> None:
    options = http_options(header_timeout_s=60.0, max_connections=5)
    ground = Ground(tmp_path, make_settings(tmp_path), server_options=options)
    ground.start()
    try:
        held = [_half_sent_request(ground.port) for _ in range(5)]
        with httpx.Client(base_url=ground.base_url, trust_env=False, timeout=20) as client:
            assert client.get("/healthz").status_code == 503
            for s in held:
                s.close()
            for _ in range(100):  # bounded: the server notices the closes within a few polls
                if client.get("/healthz").status_code == 200:
                    break
            else:
                pytest.fail("the cap did not free up after the held connections closed")
    finally:
        ground.stop()
