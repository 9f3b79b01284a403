"""``Synth`` with ``render.model = "auto"``: switching models over time against the
all-nonlinear run (``switching=False``), on scenes planned nonlinear.

For each scene: wall time of both renders (in one run, interleaved, fastest of
``--repeats``), their ratio, the share of the render spent nonlinear / linear, the tail
difference after the hand-off (dB of the peak) and the worst partial (20 Hz–5 kHz,
cents) against the all-nonlinear render. Writes ``benchmarks/results/bench_synth_auto.json``.

    PYTHONPATH=. python3 benchmarks/bench_synth_auto.py [--seconds 1.0] [--repeats 3]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, write_result  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _spectra import peak_hz  # noqa: E402  (the voice tests' peak measurement)

import reissner_audio as ra  # noqa: E402

FS = 48_000
SCENES = {
    # tests/test_synth_auto.py's: a dead bar struck hard at its centre (decays in 50 ms)
    "glockenspiel-dead-100ms": ("glockenspiel-bar", {"excitation[0].speed_m_s": 100.0, "excitation[0].position_m": 0.1,
                                                     "beam.loss.t60_low_s": 0.05, "beam.loss.t60_high_s": 0.03}),
    # the preset's bar struck at 100 m/s at its centre, its own losses (T60 2.5 / 0.6 s)
    "glockenspiel-100ms": ("glockenspiel-bar", {"excitation[0].speed_m_s": 100.0, "excitation[0].position_m": 0.1}),
    # the steel bar struck 500x harder than the preset: it flies and turns at 30 rad/s
    "steel-bar-x500": ("steel-bar", {"excitation[0].impulse_ns": 1.0}),
}  # fmt: skip


def render(preset, over, switching, frames):
    s = ra.Synth(ra.load_preset(preset, {**over, "render.model": "auto", "render.normalize": "none"}), switching=switching)
    s.prepare(FS, 512)
    out = np.zeros((frames, s.n_channels))
    t0 = time.perf_counter()
    for i in range(0, frames, 512):
        s.process(min(512, frames - i), out=out[i : i + 512])
    return out, time.perf_counter() - t0, s


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(RESULTS / "bench_synth_auto.json"))
    args = ap.parse_args(argv)
    frames = int(args.seconds * FS)
    res = {"seconds": args.seconds, "scenes": {}}
    for name, (preset, over) in SCENES.items():
        t_sw, t_nl = [], []
        for _ in range(args.repeats):
            a, ta, sa = render(preset, over, True, frames)
            b, tb, _ = render(preset, over, False, frames)
            t_sw.append(ta)
            t_nl.append(tb)
        share = sa.voice_time_s()
        sw = int(round(share.get("nonlinear", 0.0) * FS))
        peak = np.abs(b).max()
        tail = 20 * math.log10(np.abs(a - b)[sw:].max() / peak) if sw < frames else None
        X = np.abs(np.fft.rfft(b[:, 0] * np.hanning(frames)))
        f = np.fft.rfftfreq(frames, 1 / FS)
        pk = [i for i in range(2, len(f) - 1) if 20 < f[i] < 5000 and X[i] > X[i - 1] and X[i] >= X[i + 1] and X[i] > 1e-3 * X.max()]
        worst = max((abs(1200 * math.log2(peak_hz(a[:, 0], f[i] - 20, f[i] + 20, FS) / peak_hz(b[:, 0], f[i] - 20, f[i] + 20, FS))) for i in pk), default=None)
        r = {"preset": preset, "overrides": over, "scheme": sa.scene.render.scheme_name, "elements": sa.scene.beam.elements,
             "oversample": sa.oversample, "switches": sa._voice is not None, "wall_s_switching": min(t_sw),
             "wall_s_nonlinear": min(t_nl), "speedup": min(t_nl) / min(t_sw), "nonlinear_s": share.get("nonlinear", 0.0),
             "linear_s": share.get("linear", 0.0), "tail_difference_db": tail, "worst_partial_cents": worst}  # fmt: skip
        res["scenes"][name] = r
        print(f"{name}: {r['scheme']} N={r['elements']} K={r['oversample']}: switching {r['wall_s_switching']:.3f} s, "
              f"all-nonlinear {r['wall_s_nonlinear']:.3f} s ({r['speedup']:.2f}x); nonlinear {r['nonlinear_s']:.3f} s, "
              f"linear {r['linear_s']:.3f} s; tail {tail if tail is None else round(tail, 1)} dB, worst partial "
              f"{worst if worst is None else round(worst, 3)} cents")  # fmt: skip
    write_result(res, args.out, "bench_synth_auto.py", sys.argv[1:] if argv is None else argv)
    return res


if __name__ == "__main__":
    main()
