"""Every fenced code block of README.md and docs/*.md runs, so a snippet cannot crash
unnoticed.

Each page runs in its own empty folder, block after block (a preset written by one
block is there for the next):

- ```python blocks are executed as they are (they keep their renders short);
- ```toml blocks with a ``schema`` key are loaded as presets and saved as
  ``<name>.toml``, or checked as batch specs when they name a ``preset`` (others are
  only parsed); the page's folder links the repository's ``examples/`` and ``presets/``;
- ```bash / ```sh / ```console blocks run line by line: ``reissner-audio ...`` and
  ``python -m reissner_audio ...`` through the CLI in-process, ``render`` and
  ``compare`` with a short duration and a coarse mesh appended (``validate`` and
  ``bench``, which take minutes, are parsed and their preset and ``--set`` loaded),
  ``mkdir -p DIR`` made, ``python examples/… / benchmarks/…`` checked to exist;
  ``pip install`` and ``pytest`` lines, and any line ending in ``# not run``, are
  skipped. Any other command fails the test: mark it ``# not run`` or teach it here.
"""
from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import pytest

from reissner_audio.cli.main import build_parser, main
from reissner_audio.presets.loader import load_preset, parse_override, scene_from_dict

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```\s*$", re.M | re.S)
SHELL = {"bash", "sh", "console", "shell"}
#: appended to every render and compare a snippet runs (the last --set wins)
SHORT = ["--set", "render.duration_s=0.05", "--set", "beam.elements=8"]


def blocks(path: Path) -> list[tuple[str, str, int]]:
    """``(language, code, line)`` of every fenced block of a page."""
    text = path.read_text(encoding="utf-8")
    return [(m.group(1).lower(), m.group(2), text.count("\n", 0, m.start()) + 1) for m in FENCE.finditer(text)]


def shell_lines(code: str) -> list[str]:
    """Logical lines: continuations joined, ``$`` prompts and blank lines dropped."""
    out, cur = [], ""
    for raw in code.splitlines():
        line = raw.rstrip()
        if line.endswith("\\"):
            cur += line[:-1] + " "
            continue
        line = (cur + line).strip()
        cur = ""
        if line.startswith("$ "):
            line = line[2:]
        if line and not line.startswith("#"):
            out.append(line)
    return out


def _cli_argv(words: list[str]) -> list[str] | None:
    if words[:1] == ["reissner-audio"]:
        return words[1:]
    for py in ("python", "python3"):
        if words[:3] == [py, "-m", "reissner_audio"]:
            return words[3:]
    return None


def run_cli(argv: list[str]) -> None:
    command = argv[0] if argv else ""
    if command == "render":
        code = main([*argv, *SHORT, "-q"])
    elif command == "compare":
        code = main([*argv, "--set", "beam.elements=8", "--duration", "0.05", "-q"])
    elif command in ("validate", "bench"):
        args = build_parser().parse_args(argv)  # exits 2 on a bad option
        over = dict(parse_override(s) for s in (args.set or []))
        for preset in [args.preset] if command == "validate" else args.presets:
            load_preset(preset, over)
        return
    else:
        try:
            code = main(argv)
        except SystemExit as exc:  # --version, --help
            code = exc.code
    assert code == 0, f"reissner-audio {' '.join(argv)} exited with {code}"


def run_shell_line(line: str, cwd: Path) -> None:
    if line.endswith("# not run"):
        return
    for part in line.split("&&"):
        words = shlex.split(part, comments=True)
        if not words:
            continue
        while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):  # PYTHONPATH=. python3 ...
            words = words[1:]
        if words[:2] in (["pip", "install"], ["pip3", "install"]) or words[1:4] == ["-m", "pip", "install"]:
            continue
        if words[:1] == ["pytest"] or words[1:3] == ["-m", "pytest"]:
            continue
        if words[:2] == ["mkdir", "-p"]:
            for d in words[2:]:
                (cwd / d).mkdir(parents=True, exist_ok=True)
            continue
        argv = _cli_argv(words)
        if argv is not None:
            run_cli(argv)
            continue
        if words[0] in ("python", "python3") and len(words) > 1 and words[1].endswith(".py"):
            assert (ROOT / words[1]).is_file(), f"{words[1]} does not exist"
            continue
        raise AssertionError(f"a snippet line this test cannot run: {line!r} (mark it '# not run')")


def run_toml(code: str, cwd: Path) -> None:
    data = tomllib.loads(code)
    if "schema" not in data:
        return
    if "preset" in data:  # a batch spec (docs/batch.md), checked as `batch` would
        from reissner_audio.batch.spec import parse_spec

        parse_spec(data, source="snippet", base_dir=cwd)
        return
    scene = scene_from_dict(data, default_name="snippet")
    (cwd / f"{scene.name}.toml").write_text(code, encoding="utf-8")


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_code_block_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    for shipped in ("examples", "presets"):  # snippets name the repository's files relative to its root
        (tmp_path / shipped).symlink_to(ROOT / shipped, target_is_directory=True)
    for lang, code, line in blocks(page):
        where = f"{page.relative_to(ROOT)}:{line}"
        try:
            if lang == "python":
                exec(compile(code, where, "exec"), {"__name__": "__snippet__"})
            elif lang == "toml":
                run_toml(code, tmp_path)
            elif lang in SHELL:
                for cmd in shell_lines(code):
                    run_shell_line(cmd, tmp_path)
        except Exception as exc:  # name the block that failed
            raise AssertionError(f"the {lang or 'plain'} block at {where} failed: {type(exc).__name__}: {exc}") from exc


def test_the_extractor_sees_blocks_and_the_runner_refuses_unknown_lines(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # relative outputs land here, never in the checkout
    page = tmp_path / "p.md"
    page.write_text("x\n```bash\nreissner-audio presets \\\n  # c\n```\n\n```python\nprint(1)\n```\n")
    assert [(lang, n) for lang, _, n in blocks(page)] == [("bash", 2), ("python", 7)]
    lines = shell_lines("a \\\n  b  # c\n\n# only a comment\n$ c\n")
    assert [shlex.split(x, comments=True) for x in lines] == [["a", "b"], ["c"]]
    with pytest.raises(AssertionError, match="cannot run"):
        run_shell_line("rm -rf something", tmp_path)
    run_shell_line("rm -rf something  # not run", tmp_path)
    with pytest.raises(AssertionError, match="exited with 2"):
        run_shell_line("reissner-audio render steel-bar -o out/x.wav", tmp_path)  # no out/ folder
