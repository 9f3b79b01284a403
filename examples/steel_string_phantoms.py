"""Phantom partials of the pretensioned steel string: longitudinal motion that the
linearised model does not have.

Bending a string stretches it (to second order in the slope), so a transverse pluck
drives the string's axial modes, near the closed-form frequencies ``k c / (2 L)``,
``c = sqrt(E / ρ)``, and the sum frequencies of transverse partials around them (the
"phantom" partials of piano strings). In the linearised model, transverse and axial
motion are uncoupled: its axial pickup is silent.

Two pickups replace the preset's: the transverse velocity near the bridge (as in the
preset) and the axial displacement at 0.2 m.

Run from the repository root (about a minute on one core)::

    python examples/steel_string_phantoms.py

It writes ``steel_string_phantoms.png`` into ``--out DIR`` (default ``out/``; ``docs/figures/`` with
``--update-docs``) and prints its path.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.signal

import reissner_audio as ra
from reissner_audio.studies import plots
from reissner_audio.studies.compare import render_pair
from _out import out_dir, parser

PRESET = "steel-string"
PICKUPS = [
    {"position_m": 0.03, "quantity": "velocity", "direction": [0.0, 1.0, 0.0]},
    {"position_m": 0.2, "quantity": "displacement", "direction": [1.0, 0.0, 0.0]},
]
OVERRIDES = {"pickup": PICKUPS, "render.highpass_hz": 0.0}   # both ends held: no drift
DURATION_S = 0.4
FMAX_HZ = 16_000.0
PNG = "steel_string_phantoms.png"


def spectrum_db(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum (dB re 1 unit of x), Blackman–Harris, zero-padded 4×."""
    n = len(x)
    nfft = 1 << int(math.ceil(math.log2(4 * n)))
    w = scipy.signal.get_window("blackmanharris", n)
    mag = np.abs(np.fft.rfft((x - x.mean()) * w, nfft)) * 2 / w.sum()
    return np.fft.rfftfreq(nfft, 1 / fs), 20 * np.log10(mag + 1e-30)


def main() -> None:
    out = out_dir(parser(__doc__).parse_args()) / PNG
    p = render_pair(PRESET, 1.0, OVERRIDES, duration_s=DURATION_S)
    fs = p.nonlinear.sample_rate_hz
    beam = p.scene_nonlinear.beam
    c = math.sqrt(beam.material.young_pa / beam.material.density_kg_m3)
    marks = [k * c / (2 * beam.length_m) for k in range(1, 9) if k * c / (2 * beam.length_m) < FMAX_HZ]
    f, ax_nl = spectrum_db(p.nonlinear.audio[:, 1], fs)
    _, ax_lin = spectrum_db(p.linear.audio[:, 1], fs)
    _, tr_nl = spectrum_db(p.nonlinear.audio[:, 0], fs)
    _, tr_lin = spectrum_db(p.linear.audio[:, 0], fs)
    axial_model = ra.linear_model(beam).modes_of("axial")
    path = plots.spectrum_pair(
        f, ax_nl, ax_lin, out, marks_hz=marks, marks_label="k·c/(2L), c = √(E/ρ) (closed form)",
        unit="m", fmin_hz=0.0, fmax_hz=FMAX_HZ, floor_db=float(np.max(ax_nl)) - 100.0,
        title=(f"Steel string, 0.65 m at 600 N, plucked 3 mm at 0.12 L: axial displacement at 0.2 m (dB re 1 m)\n"
               f"linearised model silent (peak {np.max(np.abs(p.linear.audio[:, 1])):.1e} m); model's axial modes "
               + ", ".join(f"{x:.0f}" for x in axial_model[:3]) + " Hz"),
        panels=[("transverse velocity along y at 0.03 m: the same marks", tr_nl, tr_lin, "m/s")],
    )
    print(path)


if __name__ == "__main__":
    main()
