"""docs/presets.md and docs/cli.md are generated (python -m reissner_audio.cli.docs):
the committed pages must be what the loader and the parser say today."""
from __future__ import annotations

from pathlib import Path

import pytest

from reissner_audio.cli import docs
from reissner_audio.presets import loader
from reissner_audio.presets.reference import preset_keys

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def keys():
    return preset_keys()


@pytest.mark.parametrize("page", sorted(docs.PAGES))
def test_the_committed_page_is_the_generated_one(page):
    committed = (ROOT / page).read_text(encoding="utf-8")
    assert committed == docs.PAGES[page](), f"{page} is out of date: run `{docs.COMMAND}` and commit it"


def _leaves(tree, prefix=""):
    for name, sub in tree.items():
        key = f"{prefix}{name}"
        if isinstance(sub, list):
            yield from _leaves(sub[0], key + "[].")
        elif isinstance(sub, dict):
            yield from _leaves(sub, key + ".")
        else:
            yield key


def test_every_key_the_loader_knows_is_documented(keys):
    documented = {k.key for k in keys}
    assert set(_leaves(loader._TREE)) == documented


def test_the_reference_reports_what_the_validators_say(keys):
    rows = {(k.key, k.variant): k for k in keys}
    from reissner_audio.model.beam import MAX_ELEMENTS

    assert rows[("beam.elements", "")].allowed == f"an integer from 2 to {MAX_ELEMENTS}"
    assert rows[("beam.length_m", "")].default == "required"
    assert rows[("render.sample_rate_hz", "")].default == "48000.0"
    assert "'cayley'" in rows[("beam.strain_map", "")].allowed
    assert rows[("excitation[].impulse_ns", "kind = strike")].unit == "N·s"


def test_check_mode_fails_on_a_stale_page_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(docs, "PAGES", {"docs/cli.md": docs.cli_markdown, "docs/other.md": lambda: "new\n"})
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "cli.md").write_text("old\n")
    assert docs.main(["--root", str(tmp_path), "--check"]) == 1
    assert "run python -m reissner_audio.cli.docs" in capsys.readouterr().err
    assert (tmp_path / "docs" / "cli.md").read_text() == "old\n" and not (tmp_path / "docs" / "other.md").exists()
    assert docs.main(["--root", str(tmp_path)]) == 0
    assert docs.main(["--root", str(tmp_path), "--check"]) == 0
