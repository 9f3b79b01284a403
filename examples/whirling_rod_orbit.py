"""The whirling rod: the tip's trajectory in the cross-section plane, geometrically
exact against linearised.

A steel rod clamped at one end is struck obliquely at the tip, then across a quarter
period later, so that the tip orbits instead of swinging in a plane. Two displacement
pickups at the tip, along y and z, give its trajectory (z against y). The linearised
rod traces a fixed ellipse that only shrinks as it decays; the geometrically exact
one couples the two planes through its large deflection (and its axial shortening),
so the orbit precesses: the third panel follows the major axis of the first mode's
ellipse (the orbit low-passed below twice the first partial), period by period.

Run from the repository root (well under a minute on one core)::

    python examples/whirling_rod_orbit.py

It writes ``whirling_rod_orbit.png`` into ``--out DIR`` (default ``out/``; ``docs/figures/`` with
``--update-docs``) and prints its path.
"""
from __future__ import annotations


import numpy as np
import scipy.signal

import reissner_audio as ra
from reissner_audio.studies import plots
from reissner_audio.studies.analysis import orbit_ellipse
from reissner_audio.studies.compare import render_pair
from _out import out_dir, parser

PRESET = "whirling-rod"
OVERRIDES = {
    "pickup[0].quantity": "displacement",
    "pickup[1].quantity": "displacement",
    "render.highpass_hz": 0.0,            # a clamped rod does not drift
}
AMPLITUDE = 2.0                          # × the preset's strikes (0.15 and 0.08 N·s)
DURATION_S = 1.2
PNG = "whirling_rod_orbit.png"


def main() -> None:
    out = out_dir(parser(__doc__).parse_args()) / PNG
    p = render_pair(PRESET, AMPLITUDE, OVERRIDES, duration_s=DURATION_S)
    fs = p.nonlinear.sample_rate_hz
    t = np.arange(p.nonlinear.audio.shape[0]) / fs
    nl, lin = p.nonlinear.audio, p.linear.audio
    f1 = float(ra.linear_model(p.scene_linear.beam).modes_of("bend3")[0])
    sos = scipy.signal.butter(4, 2.0 * f1, fs=fs, output="sos")
    first = [scipy.signal.sosfiltfilt(sos, x, axis=0) for x in (nl, lin)]
    i0 = int(round(max(e.end_s for e in p.scene_nonlinear.excitations) * fs))  # once both strikes are over
    t_e, a_nl, _, _ = orbit_ellipse(first[0][i0:, 0], first[0][i0:, 1], fs, 1.0 / f1, hop_periods=2.0)
    _, a_lin, _, _ = orbit_ellipse(first[1][i0:, 0], first[1][i0:, 1], fs, 1.0 / f1, hop_periods=2.0)
    t_e = t_e + i0 / fs
    peak = np.max(np.hypot(nl[:, 0], nl[:, 1]))
    path = plots.orbit(
        nl[:, 0], nl[:, 1], lin[:, 0], lin[:, 1], out, time_s=t, ellipse=(t_e, a_nl, a_lin),
        title=(f"Whirling steel rod, 0.4 m × 6 mm, clamped, struck twice at the tip ({AMPLITUDE:g} × the preset): "
               f"tip trajectory over {DURATION_S:g} s\n(displacement pickups along y and z at 0.4 m; peak "
               f"{peak * 1e3:.0f} mm = {peak / 0.4 * 100:.0f} % of the length; first partial {f1:.1f} Hz)"),
    )
    print(path)


if __name__ == "__main__":
    main()
