"""The viewer's clients as input: a page that never reads, a closed socket, hosts that
are and are not loopback, and the headers of static files."""

from __future__ import annotations

import pytest

from .bounded import API_SCENARIO


# --------------------------------------------------------------------------- the viewer
def test_a_page_that_never_reads_stalls_neither_the_clock_nor_the_other_pages(tmp_path):
    import asyncio

    from robosquad.viewer.app import MAX_QUEUED_MESSAGES, Page
    from tests.test_viewer_ws import ACK, Horizon, Sink, clocked_server

    viewer, clock = clocked_server(tmp_path, speed=32, max_fps=64)
    viewer.session.start()

    class Stalled:
        """A socket whose peer never reads: every send waits forever."""

        def __init__(self) -> None:
            self.sends = 0

        async def send_json(self, data) -> None:
            self.sends += 1
            await asyncio.Event().wait()

        async def send_bytes(self, data) -> None:
            self.sends += 1
            await asyncio.Event().wait()

    live_sink, stuck = Sink(), Stalled()

    async def main():
        live, stalled = Page(live_sink), Page(stuck)
        live.start_writer()
        stalled.start_writer()
        viewer.pages |= {live, stalled}

        async def sleep(delay):
            for _ in range(live.in_flight):
                await viewer.handle(live, ACK)
            if clock.t + delay > 2.0:
                raise Horizon
            clock.t += delay
            for _ in range(3):  # let the writers run
                await asyncio.sleep(0)

        await viewer.handle(live, ACK)
        with pytest.raises(Horizon):
            await asyncio.wait_for(viewer.run_clock(sleep=sleep), timeout=30)
        assert stuck.sends == 1  # its writer still waits on the first send
        # the clock offered it frames (few: it acknowledges none); they were dropped
        assert stalled.dropped_frames >= 1 and len(stalled._outbox) <= MAX_QUEUED_MESSAGES
        # replies pile up no further than the bound: then the page is let go
        for _ in range(MAX_QUEUED_MESSAGES + 1):
            await stalled.send_json({"type": "state"})
        assert stalled.gone and not stalled._outbox
        await live.stop_writer()
        await stalled.stop_writer()

    asyncio.run(main())
    assert viewer.session.sim.steps_done == 64  # the clock kept its pace
    steps = [f["step"] for f in live_sink.frames]
    assert steps[-1] == 64 and len(steps) >= 60


def test_a_closed_socket_is_dropped_quietly():
    import asyncio

    from robosquad.viewer.app import Page

    class Closed:
        async def send_json(self, data):
            raise RuntimeError('Cannot call "send" once a close message has been sent.')

        send_bytes = send_json

    async def main():
        page = Page(Closed())
        page.start_writer()
        await page.send_json({"type": "error", "error": "x"})  # queues, never raises
        for _ in range(5):
            await asyncio.sleep(0)
        assert page.gone
        await page.send_bytes(b"frame")  # still quiet
        await page.stop_writer()

    asyncio.run(main())


@pytest.mark.parametrize(
    "host, loop",
    [
        ("127.0.0.1", True),
        ("127.0.0.2", True),
        ("127.255.1.9", True),
        ("::1", True),
        ("[::1]", True),
        ("localhost", True),
        ("LOCALHOST", True),
        ("0.0.0.0", False),
        ("192.168.1.4", False),
        ("::", False),
        ("example.org", False),
    ],
)
def test_loopback_is_recognised_by_address(host, loop):
    from robosquad.viewer.app import is_loopback

    assert is_loopback(host) is loop


def test_host_check_holds_on_any_loopback_address_and_static_files_carry_the_headers():
    import asyncio

    import httpx

    from robosquad.viewer import ViewerServer

    viewer = ViewerServer(str(API_SCENARIO), examples={}, host="127.0.0.2")

    async def main():
        # no lifespan: these requests need no clock
        transport = httpx.ASGITransport(app=viewer.app)
        async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.2:8765") as c:
            forged = await c.get("/status", headers={"host": "evil.example"})
            status = await c.get("/status")
            static = await c.get("/static/app.js")
        return forged, status, static

    forged, status, static = asyncio.run(main())
    assert forged.status_code == 400 and status.status_code == 200
    assert static.status_code == 200
    assert static.headers["x-content-type-options"] == "nosniff"
    assert "default-src 'none'" in static.headers["content-security-policy"]
