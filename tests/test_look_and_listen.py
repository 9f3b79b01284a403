"""Look and listen: ``compare`` writes index.html beside its WAVs and figures, and a
RenderResult shows as an inline audio player in Jupyter."""
from __future__ import annotations

import base64
import io
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

import reissner_audio as ra


class Links(HTMLParser):
    """Every src/href of a page, the <audio> sources, and the table's body rows."""

    def __init__(self):
        super().__init__()
        self.links, self.audio, self.rows = [], [], 0
        self._in_body = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if key in a:
                self.links.append(a[key])
        if tag == "audio":
            assert "controls" in a
            self.audio.append(a["src"])
        if tag == "tbody":
            self._in_body = True
        if tag == "tr" and self._in_body:
            self.rows += 1

    def handle_endtag(self, tag):
        if tag == "tbody":
            self._in_body = False


def parse(text: str) -> Links:
    p = Links()
    p.feed(text)
    p.close()
    return p


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """``reissner-audio compare`` at two amplitudes: its folder and what it printed."""
    import contextlib

    from reissner_audio.cli.main import main

    out = tmp_path_factory.mktemp("cmp") / "steel-bar-compare"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["compare", "steel-bar", "-o", str(out), "--amplitudes", "1", "300", "--duration", "0.1",
                     "--set", "beam.elements=6"])  # fmt: skip
    assert code == 0
    return out, printed.getvalue()


def test_compare_page_links_every_file_it_names_and_nothing_outside(compared):
    out, printed = compared
    page = out / "index.html"
    assert f"wrote {page}" in printed and page.is_file()
    p = parse(page.read_text(encoding="utf-8"))
    assert p.links, "the page links nothing"
    for link in p.links:
        assert "://" not in link and not link.startswith(("/", "data:")) and ".." not in Path(link).parts, link
        assert (out / link).is_file(), f"{link} is referenced but not written"
    # each amplitude: its two renders in players, one table row; every figure and the numbers linked
    assert p.rows == 2
    assert sorted(p.audio) == sorted(f.name for f in out.glob("*.wav")) and len(p.audio) == 4
    assert {f.name for f in out.glob("*.png")} <= set(p.links) and len(list(out.glob("*.png"))) == 5
    assert {f.name for f in out.glob("*.json")} <= set(p.links)


def _player_audio(html_text: str) -> tuple[np.ndarray, int]:
    (src,) = parse(html_text).audio
    head, _, data = src.partition(",")
    assert head == "data:audio/wav;base64"
    pcm, fs = sf.read(io.BytesIO(base64.b64decode(data)), dtype="int16", always_2d=True)
    assert sf.info(io.BytesIO(base64.b64decode(data))).subtype == "PCM_16"
    return pcm, fs


def test_render_result_shows_as_a_player_of_its_own_audio():
    r = ra.render("steel-bar", {"render.duration_s": 0.02, "beam.elements": 6})
    text = r._repr_html_()
    pcm, fs = _player_audio(text)
    assert fs == 48000 and pcm.shape == r.audio.shape
    assert np.max(np.abs(pcm / 32767.0 - r.audio)) <= 0.5 / 32767 + 1e-12  # 16-bit rounding, nothing else
    assert r.scheme in text and "48000 Hz" in text


def test_a_physical_units_render_plays_at_full_scale():
    r = ra.render("steel-bar", {"render.duration_s": 0.02, "beam.elements": 6, "render.normalize": "none"})
    pcm, _ = _player_audio(r._repr_html_())
    expected = r.audio / np.max(np.abs(r.audio)) * 10 ** (-1 / 20)
    assert np.max(np.abs(pcm / 32767.0 - expected)) <= 0.5 / 32767 + 1e-12
    assert np.max(np.abs(r.audio)) < 0.5  # so the player did scale (m/s of a struck bar)
