"""GIF, MP4 and self-contained HTML exports: from Python and through `robosquad run`."""

from __future__ import annotations

import re
from html.parser import HTMLParser

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from robosquad.api import simulate
from robosquad.cli import main as cli_main
from robosquad.export import export_gif, export_html, export_mp4, frame_indices
from robosquad.export.html import read_replay
from tests.test_viewer_support import ARTIFACTS, chromium, column3, write


@pytest.fixture(scope="module")
def result():
    return simulate(column3(steps=60))


def test_frame_indices():
    assert frame_indices(10, 100).tolist() == list(range(11))
    idx = frame_indices(600, 50)
    assert len(idx) == 50 and idx[0] == 0 and idx[-1] == 600
    assert frame_indices(10, 100, every=4).tolist() == [0, 4, 8, 10]
    with pytest.raises(ValueError):
        frame_indices(10, 1)


def test_gif(result, tmp_path):
    info = export_gif(result, tmp_path / "a.gif", max_frames=12)
    assert info.frames == 12 and info.steps[0] == 0 and info.steps[-1] == 60
    with Image.open(info.path) as im:
        assert im.format == "GIF" and im.n_frames == 12
        im.seek(11)
        assert im.size[0] > 100 and im.size[1] > 100


def test_mp4(result, tmp_path):
    info = export_mp4(result, tmp_path / "a.mp4", max_frames=15, fps=10)
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(info.path))
    assert frames == info.frames == 15
    assert secs == pytest.approx(1.5, abs=0.11)
    reader = imageio_ffmpeg.read_frames(str(info.path))
    meta = next(reader)
    assert meta["codec"] == "h264" and meta["size"][0] % 2 == 0
    first = np.frombuffer(next(reader), np.uint8)
    assert first.size == meta["size"][0] * meta["size"][1] * 3 and first.std() > 0
    reader.close()


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.tags = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href", "action", "data", "poster") and v:
                self.refs.append(v)


def test_html_is_self_contained_and_replays(result, tmp_path):
    info = export_html(result, tmp_path / "replay.html")
    text = info.path.read_text(encoding="utf-8")
    p = _Refs()
    p.feed(text)
    assert p.refs == [] and "link" not in p.tags and "iframe" not in p.tags
    assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I)
    data = read_replay(info.path)
    assert data["frames"] == info.frames == 61
    np.testing.assert_allclose(data["pose"], result.trajectory.astype(np.float32))
    # the file opens in a browser straight from disk: play, pause and scrub work
    with chromium((900, 600)) as page:
        page.goto(info.path.as_uri())
        assert page.evaluate("window.replay.data.frames") == 61
        page.fill("#scrub", "30")
        page.dispatch_event("#scrub", "input")
        assert page.evaluate("window.replay.frame") == 30
        assert "step 30" in page.text_content("#time")
        page.select_option("#speed", "2")  # 20 frames a second: 1.5 s to the end
        page.click("#play")
        page.wait_for_function("() => window.replay.frame > 31")
        page.click("#play")
        assert page.evaluate("window.replay.playing") is False
        stopped = page.evaluate("window.replay.frame")
        assert 31 < stopped < 60
        page.wait_for_timeout(200)
        assert page.evaluate("window.replay.frame") == stopped
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "replay-html.png"))
        assert page.errors == []


def test_run_command_writes_the_exports(tmp_path):
    scen = write(tmp_path / "c.yaml", column3(steps=30))
    out = tmp_path / "out"
    rc = cli_main(
        [
            "run",
            str(scen),
            "--out",
            str(out),
            "--gif",
            "--mp4",
            "--html",
            "--no-snapshot",
            "-q",
        ]
    )
    assert rc == 0
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 31
    assert imageio_ffmpeg.count_frames_and_secs(str(out / "animation.mp4"))[0] == 31
    assert read_replay(out / "replay.html")["frames"] == 31
    assert (out / "metrics.json").exists()


def test_a_gif_cut_short_keeps_the_earlier_file(result, tmp_path, monkeypatch):
    """A GIF export that fails while it writes (the writer raises after its first
    bytes, as Ctrl-C or a full disk would) leaves the file that was there and no
    temporary beside it."""
    from matplotlib.animation import PillowWriter

    gif = tmp_path / "a.gif"
    gif.write_bytes(b"earlier gif")

    def half_written(self, *args, **kwargs):
        with open(self.outfile, "wb") as fh:
            fh.write(b"GIF89a half")
        raise KeyboardInterrupt

    monkeypatch.setattr(PillowWriter, "finish", half_written)
    with pytest.raises(KeyboardInterrupt):
        export_gif(result, gif, max_frames=4)
    assert gif.read_bytes() == b"earlier gif"
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]
