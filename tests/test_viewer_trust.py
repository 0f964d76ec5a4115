"""A viewer bound beyond loopback: the printed URL's token is needed by every request and
the websocket, only this machine's names (and --allow-host ones) are served, and a page
that rebinds its own name to this machine (matching Host and Origin) is refused. The
editor refuses file names that hide what they are."""

from __future__ import annotations

import asyncio
import json
from urllib.parse import parse_qs, urlsplit

import httpx
import pytest
import websockets

from robosquad.viewer import RunningViewer, ViewerServer
from robosquad.viewer.editor import EditError, Workspace
from tests.test_viewer_support import column3, write


@pytest.fixture(scope="module")
def wide(tmp_path_factory):
    d = tmp_path_factory.mktemp("viewer")
    viewer = ViewerServer(write(d / "column.yaml", column3()), host="0.0.0.0",
                          allow_hosts=("robots.lan",))
    viewer.session.advance(1)
    viewer.session.reset()
    with RunningViewer(viewer, host="0.0.0.0") as rv:
        yield rv


def _parts(rv):
    u = urlsplit(rv.url)
    return f"http://127.0.0.1:{u.port}", u.port, parse_qs(u.query)["token"][0]


def test_the_printed_url_carries_a_token_that_every_request_needs(wide):
    base, _, token = _parts(wide)
    assert len(token) >= 24 and token == wide.viewer.token
    with httpx.Client() as h:
        for path in ("/", "/status", "/static/app.js"):
            r = h.get(base + path)
            assert r.status_code == 403, path
            assert "token" in r.text
        # a token one character off (its last changed: "x", or "y" where it ends in "x")
        wrong = token[:-1] + ("y" if token.endswith("x") else "x")
        assert h.get(base + "/?token=" + wrong).status_code == 403
        assert h.get(base + "/status", headers={"authorization": "Bearer " + token}
                     ).status_code == 200
        # the page's first request sets a same-site cookie; its later requests carry it
        first = h.get(wide.url.replace(urlsplit(wide.url).netloc, urlsplit(base).netloc))
        assert first.status_code == 200
        assert "samesite=strict" in first.headers["set-cookie"].lower()
        assert "httponly" in first.headers["set-cookie"].lower()
        assert h.get(base + "/status").json()["robots"] == 3


def _ws(base: str, **kw):
    return websockets.connect(base.replace("http://", "ws://") + "/ws", **kw)


def test_the_websocket_needs_the_token(wide):
    base, port, token = _parts(wide)

    async def main():
        with pytest.raises(websockets.InvalidStatus):
            async with _ws(base):
                pass
        with pytest.raises(websockets.InvalidStatus):
            async with _ws(base, additional_headers={"cookie": f"robosquad_view_{port}=nope"}):
                pass
        async with _ws(base, additional_headers={"cookie": f"robosquad_view_{port}={token}"},
                       origin=base) as ws:
            assert json.loads(await ws.recv())["type"] == "scene"
        # the query form: ws://host/ws?token=...
        url = base.replace("http://", "ws://") + "/ws?token=" + token
        async with websockets.connect(url) as ws:
            assert json.loads(await ws.recv())["type"] == "scene"

    asyncio.run(main())


def test_dns_rebinding_with_a_matching_origin_is_refused(wide):
    base, port, token = _parts(wide)
    evil = f"evil.example:{port}"
    auth = {"authorization": "Bearer " + token}
    with httpx.Client() as h:
        # a name rebound to this machine: Host is the attacker's, the token even right
        r = h.get(base + "/status", headers={"host": evil, **auth})
        assert r.status_code == 400
        # an allowed name works
        assert h.get(base + "/status", headers={"host": f"robots.lan:{port}", **auth}
                     ).status_code == 200

    async def main():
        with pytest.raises(websockets.InvalidStatus):
            async with _ws(base, origin=f"http://{evil}",
                           additional_headers={"host": evil, **auth}):
                pass
        # Host allowed but the page's Origin another site: refused too
        with pytest.raises(websockets.InvalidStatus):
            async with _ws(base, origin=f"http://evil.example:{port}",
                           additional_headers=auth):
                pass

    asyncio.run(main())


def test_loopback_needs_no_token_unless_given(tmp_path):
    v = ViewerServer(write(tmp_path / "c.yaml", column3()))
    assert v.token is None
    assert ViewerServer(write(tmp_path / "c.yaml", column3()), token="s3cret").token == "s3cret"


@pytest.mark.parametrize("name", [
    " .yaml", " a.yaml", "a .yaml", "a.yaml ", "sub /a.yaml", " sub/a.yaml",
    "a\u202e.yaml", "evil\u202elmy.yaml", "a\u2066b.yaml", "a\x01.yaml", "a\nb.yaml",
    "a\x7f.yaml", "a\u200bb.yaml",
])
def test_the_editor_refuses_names_that_hide_what_they_are(tmp_path, name):
    ws = Workspace(tmp_path)
    (tmp_path / "sub").mkdir()
    with pytest.raises(EditError, match="refused") as exc:
        ws.write(name, "schema_version: 1\n", overwrite=False)
    assert "\u202e" not in str(exc.value) and "\x01" not in str(exc.value)
    assert [p.name for p in tmp_path.iterdir()] == ["sub"]


def test_the_editor_still_saves_ordinary_names(tmp_path):
    ws = Workspace(tmp_path)
    for name in ("a b.yaml", "täst.yml", "x-1_2.yaml"):
        assert ws.write(name, "schema_version: 1\n", overwrite=False).name == name
