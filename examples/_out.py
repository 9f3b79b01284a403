"""Where the example scripts write: ``--out DIR`` (default ``out/``), or the shipped
figures in ``docs/figures/`` with ``--update-docs``."""
from __future__ import annotations

import argparse
from pathlib import Path

DOCS_FIGURES = Path(__file__).resolve().parent.parent / "docs" / "figures"


def parser(doc: str) -> argparse.ArgumentParser:
    """An argument parser with ``--out`` and ``--update-docs`` (the first line of ``doc`` as description)."""
    ap = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    ap.add_argument("--out", default="out", metavar="DIR", help="folder for the figures and data (default out/)")
    ap.add_argument("--update-docs", action="store_true", help="write the figures into docs/figures/ instead")
    return ap


def out_dir(args: argparse.Namespace) -> Path:
    """The folder to write into (created if needed)."""
    out = DOCS_FIGURES if args.update_docs else Path(args.out).expanduser()
    out.mkdir(parents=True, exist_ok=True)
    return out
