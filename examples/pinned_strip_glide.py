"""Pitch glide of the pinned strip: the fundamental against time at three strengths,
geometrically exact against linearised (the same beam, the same step).

A steel strip pinned at both ends is also held axially, so bending stretches it: the
tension, and with it the pitch, rises with the amplitude and falls back as the
vibration decays. The linearised model keeps its pitch whatever the strength.

Run from the repository root (about a minute on one core)::

    python examples/pinned_strip_glide.py

It writes ``pinned_strip_glide.png`` into ``--out DIR`` (default ``out/``; ``docs/figures/`` with
``--update-docs``) and prints its path.
"""
from __future__ import annotations


import numpy as np

from reissner_audio.studies import plots
from reissner_audio.studies.compare import fundamental_of, fundamental_tracks, render_pair
from _out import out_dir, parser

PRESET = "pinned-strip"
AMPLITUDES = (0.1, 0.3, 1.0)            # × the preset's strike (0.25 N·s)
OVERRIDES = {"beam.elements": 16}       # the first partials to < 0.1 %, four times cheaper
DURATION_S = 1.5
PNG = "pinned_strip_glide.png"


def main() -> None:
    out = out_dir(parser(__doc__).parse_args()) / PNG
    pairs = [render_pair(PRESET, a, OVERRIDES, duration_s=DURATION_S) for a in AMPLITUDES]
    fs = pairs[0].nonlinear.sample_rate_hz
    nl = [p.nonlinear.audio[:, 0] for p in pairs]
    lin = [p.linear.audio[:, 0] for p in pairs]
    f0 = fundamental_of(pairs[-1].scene_linear, lin[-1], fs)
    tracks = fundamental_tracks(nl, fs, f0)
    lin_tracks = fundamental_tracks(lin, fs, f0)
    ref = float(np.nanmedian(np.concatenate([f for _, f in lin_tracks])))
    pk = pairs[0].scene_nonlinear.pickups[0]
    path = plots.pitch_glide(
        [t for t, _ in tracks], [1200 * np.log2(f / ref) for _, f in tracks], AMPLITUDES, ref, out,
        linear_times_s=[t for t, _ in lin_tracks], linear_cents=[1200 * np.log2(f / ref) for _, f in lin_tracks],
        title=(f"Pinned steel strip, struck at 0.37 L with A × 0.25 N·s: pitch of the fundamental\n"
               f"({pk.quantity} at {pk.position_m:g} m; linearised model dashed at {ref:.2f} Hz)"),
    )
    print(path)


if __name__ == "__main__":
    main()
