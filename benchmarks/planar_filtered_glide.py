"""The pinned strip's glide at its preset strike (about 2300 cents), docs/theory.md §15.9:
the fundamental's track of ``lgvi-planar-filtered`` at N = 32 and the K the planner gives
it (its pilot), and of ``lgvi-planar`` at N = 32, K = 15, each against a fine reference
(``lgvi-planar`` at N = 96, its own K), over a short render. Frame-by-frame peak of the
fundamental (Hann window of 2048 samples, 16× zero padding, parabolic interpolation,
hop 240), 20–280 ms; the worst and RMS cents off the reference, and the scheme's wall time.

Run: ``PYTHONPATH=. python3 benchmarks/planar_filtered_glide.py [--duration 0.3] [--out PATH]``
"""
import argparse
import sys
import time

import numpy as np
from _common import RESULTS, write_result

import reissner_audio as ra


def _render(overrides: dict, duration_s: float):
    scene = ra.load_preset("pinned-strip", {"render.duration_s": duration_s, **overrides})
    synth = ra.Synth(scene)
    synth.prepare(48_000, 1024)
    n = int(duration_s * 48_000)
    t0 = time.perf_counter()
    out = np.concatenate([synth.process(min(1024, n - i)) for i in range(0, n, 1024)])
    return out[:, 0], synth.scheme_name, synth.oversample, time.perf_counter() - t0


def fundamental_track(x: np.ndarray, fs: float, lo_hz: float = 30.0, hi_hz: float = 400.0):
    """``(t, f)``: the strongest peak in ``[lo_hz, hi_hz]`` of each frame (module doc)."""
    n, hop, pad = 2048, 240, 16
    w = np.hanning(n)
    freqs = np.fft.rfftfreq(n * pad, 1 / fs)
    band = np.flatnonzero((freqs >= lo_hz) & (freqs <= hi_hz))
    t, f = [], []
    for i0 in range(0, len(x) - n, hop):
        mag = np.log(np.abs(np.fft.rfft(w * x[i0 : i0 + n], n * pad)) + 1e-300)
        i = band[np.argmax(mag[band])]
        a, b, c = mag[i - 1], mag[i], mag[i + 1]
        d = 0.5 * (a - c) / (a - 2 * b + c)
        t.append((i0 + n / 2) / fs)
        f.append((i + d) * fs / (n * pad))
    return np.array(t), np.array(f)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.3)
    ap.add_argument("--out", default=str(RESULTS / "planar_filtered_glide.json"))
    args = ap.parse_args(argv)
    runs = {
        "lgvi-planar-filtered N=32 (planned K)": {"beam.elements": 32},
        "lgvi-planar N=32 K=15": {"beam.elements": 32, "render.oversample": 15},
    }
    ref_k = ra.load_preset("pinned-strip", {"beam.elements": 96, "render.scheme": "lgvi"}).oversampling()[0]
    x_ref, name, k, wall = _render({"beam.elements": 96, "render.oversample": ref_k}, args.duration)
    t, f_ref = fundamental_track(x_ref, 48_000.0)
    keep = (t >= 0.02) & (t <= args.duration - 0.02)
    result = {"reference": {"scheme": name, "elements": 96, "oversample": k, "wall_s": wall,
                            "f_start_hz": float(f_ref[keep][0]), "f_end_hz": float(f_ref[keep][-1])}}
    print(f"reference {name} N = 96 K = {k}: fundamental {f_ref[keep][0]:.1f} -> {f_ref[keep][-1]:.1f} Hz "
          f"({1200 * np.log2(f_ref[keep][0] / f_ref[keep][-1]):.0f} cents over the window), {wall:.2f} s")
    for label, over in runs.items():
        x, name, k, wall = _render(over, args.duration)
        _, f = fundamental_track(x, 48_000.0)
        c = 1200 * np.log2(f[keep] / f_ref[keep])
        result[label] = {"scheme": name, "oversample": k, "wall_s": wall, "worst_cents": float(np.abs(c).max()),
                         "rms_cents": float(np.sqrt(np.mean(c * c)))}
        print(f"{label}: ran {name} K = {k}: worst {np.abs(c).max():.2f} cents, RMS {np.sqrt(np.mean(c * c)):.2f} "
              f"cents off the reference; {wall:.2f} s", flush=True)
    write_result(result, args.out, "planar_filtered_glide.py", sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    main()
