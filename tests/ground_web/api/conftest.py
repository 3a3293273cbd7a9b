"""A real ground station on 127.0.0.1 (uvicorn in a thread, port 0) for API tests."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn

from ground_web.api.app import create_app
from ground_web.api.ws import uvicorn_ws_options
from ground_web.settings import GroundSettings
from ground_web.store import Store

OPERATOR_TOKEN = "operator-token-for-tests-0123456789"
VEHICLE_TOKEN = "vehicle-token-for-tests-0123456789"
FIELDS = Path(__file__).resolve().parents[2] / "data" / "fields"


class ServerThread:
    """uvicorn serving one app in a background thread; bounded start and stop."""

    def __init__(self, settings: GroundSettings, **options: Any) -> None:
        self.settings = settings
        self.announced: list[str] = []
        self.app = app = create_app(settings, announce_token=self.announced.append)
        config = uvicorn.Config(
            app,
            host="127.0.0.1",
            port=0,
            log_level="warning",
            lifespan="on",
            **uvicorn_ws_options(),
            **options,
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def start(self) -> int:
        self.thread.start()
        for _ in range(500):  # up to 10 s
            if self.server.started:
                break
            if not self.thread.is_alive():
                raise RuntimeError("the server thread ended during start-up")
            time.sleep(0.02)
        else:
            raise RuntimeError("the server did not start within 10 s")
        sockets = self.server.servers[0].sockets
        port: int = sockets[0].getsockname()[1]
        return port

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)
        assert not self.thread.is_alive(), "server thread did not stop"


@dataclass
class Ground:
    """A running ground station and what a client needs to talk to it."""

    data_dir: Path
    settings: GroundSettings
    server: ServerThread | None = None
    port: int = 0
    # Extra uvicorn.Config keywords (TLS, limits), as ground_web.serve.http_options gives them.
    server_options: dict[str, Any] = field(default_factory=dict)
    clients: list[httpx.Client] = field(default_factory=list)

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_vehicle_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}/ws/vehicle"

    @property
    def ws_ui_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}/ws/ui?token={OPERATOR_TOKEN}"

    @property
    def store(self) -> Store:
        """The running app's store (to check that bad requests changed nothing)."""
        assert self.server is not None
        store: Store = self.server.app.state.store
        return store

    def start(self) -> None:
        self.server = ServerThread(self.settings, **self.server_options)
        self.port = self.server.start()

    def stop(self) -> None:
        for client in self.clients:
            client.close()
        self.clients.clear()
        if self.server is not None:
            self.server.stop()
            self.server = None

    def restart(self) -> None:
        self.stop()
        self.start()

    def client(self, token: str | None = OPERATOR_TOKEN) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        client = httpx.Client(
            base_url=self.base_url, headers=headers, timeout=30.0, trust_env=False
        )
        self.clients.append(client)
        return client

    def async_client(self) -> httpx.AsyncClient:
        return httpx.AsyncClient(
            base_url=self.base_url,
            headers={"Authorization": f"Bearer {OPERATOR_TOKEN}"},
            timeout=30.0,
            trust_env=False,
        )


def make_settings(data_dir: Path, **overrides: object) -> GroundSettings:
    values: dict[str, object] = {
        "data_dir": data_dir,
        "operator_token": OPERATOR_TOKEN,
        "vehicle_tokens": {"uav1": VEHICLE_TOKEN},
        "resend_interval_s": 0.2,
        "ack_timeout_s": 3.0,
        "telemetry_flush_interval_s": 0.1,
        "max_upload_bytes": 2 * 2**20,
        **overrides,
    }
    return GroundSettings.model_validate(values)


@pytest.fixture
async def api(ground: Ground) -> AsyncIterator[httpx.AsyncClient]:
    """An async REST client of the running station, with the operator token."""
    async with ground.async_client() as client:
        yield client


@pytest.fixture
def ground(tmp_path: Path) -> Iterator[Ground]:
    g = Ground(tmp_path, make_settings(tmp_path))
    g.start()
    yield g
    g.stop()


def field_bytes(name: str = "fields2cover.geojson") -> bytes:
    return (FIELDS / name).read_bytes()


def upload_fence(
    client: httpx.Client, feature: str = "f2c_nl_test_parcel", name: str = "fields2cover.geojson"
) -> dict[str, object]:
    response = client.post(
        "/api/fences",
        files={"file": (name, field_bytes(name), "application/geo+json")},
        data={"feature": feature},
    )
    assert response.status_code == 201, response.text
    body: dict[str, object] = response.json()
    return body


async def new_plan(
    ground: Ground, api: httpx.AsyncClient, width_m: float = 20.0, **request: object
) -> dict[str, Any]:
    """A plan over a freshly uploaded test field (``request`` adds to the plan request)."""
    fence = await asyncio.to_thread(upload_fence, ground.client())
    response = await api.post(
        "/api/plans", json={"fence_id": fence["id"], "width_m": width_m, **request}
    )
    assert response.status_code == 201, response.text
    plan: dict[str, Any] = response.json()
    return plan
