"""Shared fixtures of the viewer tests: a run folder, a websocket client of the viser server.

Every test module here needs the viz extra (viser, trimesh) and skips itself without it
(``pytest.importorskip`` at its top); this file imports neither at import time.
No browser: the scene is read on the server (``server.scene``) and through a websocket
client that speaks viser's wire format (zstd-compressed msgpack), as the browser does.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _decode(raw: bytes) -> list[dict]:
    """The messages of one server frame: [decompressed size][compressed size][zstd msgpack][buffers]."""
    import msgspec
    import zstandard

    size, packed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16:16 + packed], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


def client_session(port: int, send: Iterable[dict] = (), until: Callable[[], bool] | None = None) -> list[dict]:
    """Connect as a browser does, read the scene until the server says its backlog is done,
    then send ``send`` (client messages, e.g. a gizmo drag) and stay connected until
    ``until()`` holds (the server handles client messages on its own threads; at most 20 s,
    then the caller's assertion fails); returns the messages received."""
    import msgspec
    import viser
    from websockets.sync.client import connect

    messages: list[dict] = []
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                 open_timeout=20) as ws:
        while not any(m.get("type") == "ReplayDoneMessage" for m in messages):
            messages += _decode(ws.recv(timeout=20))
        for message in send:
            ws.send(msgspec.msgpack.encode(message))
        deadline = time.monotonic() + 20.0
        while until is not None and not until() and time.monotonic() < deadline:
            time.sleep(0.01)
    return messages


@pytest.fixture
def viser_client() -> Callable[..., list[dict]]:
    """:func:`client_session` as a fixture."""
    return client_session


@pytest.fixture(scope="session")
def cs2_run(tmp_path_factory) -> Path:
    """Case study 2 run by fps-qp into a folder (once per session)."""
    from fps_qp.config import load_config
    from fps_qp.runner import run

    out = tmp_path_factory.mktemp("viz") / "case_study_2"
    result = run(load_config(ROOT / "experiments" / "case_study_2.yaml"), out_dir=out, progress=False)
    assert result.reached
    return out


@pytest.fixture
def cs2_config():
    from fps_qp.config import load_config

    return load_config(ROOT / "experiments" / "case_study_2.yaml")
