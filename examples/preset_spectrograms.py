"""A spectrogram of every shipped preset, and the gallery page that shows them.

Each preset is rendered at its defaults but for the length (``--duration``, default
1.5 s, ``render.tail = "cut"``), its first channel drawn as a spectrogram (dB re the
render's peak, 0–6 kHz) with the preset's "listen for" line as the caption.

Run from the repository root (a few minutes on one core)::

    python examples/preset_spectrograms.py --out out/presets [--duration 1.5] [--update-docs]

It writes ``<out>/<preset>.png`` and prints the paths. ``--update-docs`` writes them to
``docs/figures/presets/`` instead and rewrites ``docs/presets_gallery.md``.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads steal a core on a 2-core machine

import argparse  # noqa: E402
import textwrap  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.presets.loader import list_presets  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "figures" / "presets"
GALLERY = ROOT / "docs" / "presets_gallery.md"


def spectrogram(name: str, description: str, duration_s: float, path: Path) -> Path:
    r = ra.render(name, {"render.duration_s": duration_s, "render.tail": "cut"})
    x = r.audio[:, 0]
    f, t, s = scipy.signal.spectrogram(x, r.sample_rate_hz, nperseg=2048, noverlap=1536)
    db = 10 * np.log10(np.maximum(s / s.max(), 1e-12))
    fig, ax = plt.subplots(figsize=(7, 3.6))
    m = ax.pcolormesh(t, f, db, vmin=-90, vmax=0, shading="auto", cmap="magma")
    ax.set_ylim(0, 6000)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"{name} ({r.scheme}, pickup 0)", fontsize=10)
    listen = description.split("Listen for:", 1)[-1].strip()
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap("Listen for: " + listen, 110)), fontsize=7, va="bottom")
    fig.colorbar(m, ax=ax, label="dB re peak")
    fig.subplots_adjust(bottom=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/presets"), help="folder for the PNGs")
    ap.add_argument("--duration", type=float, default=1.5, help="seconds rendered per preset")
    ap.add_argument("--update-docs", action="store_true", help="write into docs/ and rewrite docs/presets_gallery.md")
    args = ap.parse_args()
    out = DOCS if args.update_docs else args.out
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, description in list_presets():
        path = spectrogram(name, description, args.duration, out / f"{name}.png")
        print(path)
        rows.append((name, description))
    if args.update_docs:
        lines = ["# Presets gallery", "",
                 f"Every shipped preset at its defaults, the first {args.duration:g} s of its first channel "
                 "(`python examples/preset_spectrograms.py --update-docs` redraws them; the tails, tuning and "
                 "new presets are in [presets-guide.md](presets-guide.md)).", ""]  # fmt: skip
        for name, description in rows:
            lines += [f"## {name}", "", description, "", f"![spectrogram of {name}](figures/presets/{name}.png)", ""]
        GALLERY.write_text("\n".join(lines))
        print(GALLERY)


if __name__ == "__main__":
    main()
