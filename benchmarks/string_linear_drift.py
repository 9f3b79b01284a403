"""Why the steel string's linear tail drifts from its nonlinear one (issue 15, item 3).

One tuned note of ``steel-string`` (C4 by default), started from the same small modal
state (every elastic mode below 5 kHz, 1 mm/s peak: the nonlinear scheme is linear) on
``lgvi`` and on its linearisation ``modal-leapfrog`` at the same step, losses off and
on. Every ``hop`` steps both states are projected on the modes (the log map about
rest, mass-weighted projection) and compared mode by mode: the amplitude decay rate
fitted on each, and the difference of the two modal trajectories against the largest
amplitude. It also prints the rate the scheme's Kelvin–Voigt damping *should* give a
mode, ``α/2 + (η/2) φᵀ K_mat φ`` with ``K_mat`` the stiffness without the pretension
(the damping acts on ``C ε̇`` only, docs/theory.md §7), against the modal model's
``α/2 + η ω²/2``.

Run from the repository root::

    PYTHONPATH=. python3 benchmarks/string_linear_drift.py [--note 60] [--seconds 0.2]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402
from _common import RESULTS, environment  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.engine._carried_kernels import rest_log  # noqa: E402
from reissner_audio.engine.tuning import note_hz, tune_scene  # noqa: E402
from reissner_audio.model.beam import rest_configuration  # noqa: E402
from reissner_audio.model.linear import linear_model  # noqa: E402
from reissner_audio.schemes.base import get_scheme  # noqa: E402

BAND_HZ = 5000.0


def untensioned(beam):
    return dataclasses.replace(beam, boundary=dataclasses.replace(beam.boundary, tension_n=0.0))


def run(beam, dt, steps, hop, v0, modes, phi):
    """Modal displacements ``(hops, modes)`` of lgvi, modal-leapfrog and modal-leapfrog with
    the rates ``α/2 + ηω²/2`` of every mode (before this work) from body velocity ``v0``."""
    lm = linear_model(beam)
    m_phi = lm.mass_sparse @ phi
    q0, r0 = rest_configuration(beam)
    nl = get_scheme("lgvi")(beam, dt)
    ml = get_scheme("modal-leapfrog")(beam, dt)
    old = get_scheme("modal-leapfrog")(beam, dt)
    alpha, eta = beam.loss_coefficients
    old.decay = 0.5 * alpha + 0.5 * eta * old.omega**2
    old._A, old._B = old._transitions()
    for s in (nl, ml, old):
        s.set_velocity(v0)
    n = steps // hop
    a, b, c = (np.zeros((n, len(modes))) for _ in range(3))
    delta = np.zeros((beam.nodes, 6))
    for i in range(n):
        nl.advance(hop)
        ml.advance(hop)
        old.advance(hop)
        rest_log(nl.q, nl.r, q0, r0, delta)
        a[i] = m_phi.T @ delta.reshape(-1)
        b[i] = ml.qm[modes]
        c[i] = old.qm[modes]
    return a, b, c


def fitted_rates(x, t, omega):
    """Amplitude decay rate (1/s) of each column: log of its RMS over the first and the
    last tenth (a whole number of its periods is not needed at 10+ periods per window)."""
    m = max(len(t) // 10, 2)
    e0 = np.sqrt(np.mean(x[:m] ** 2, axis=0))
    e1 = np.sqrt(np.mean(x[-m:] ** 2, axis=0))
    return np.log(e0 / e1) / (t[-m:].mean() - t[:m].mean())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--note", type=int, default=60)
    ap.add_argument("--seconds", type=float, default=0.2)
    ap.add_argument("-o", "--output", default=str(RESULTS / "string_linear_drift.json"))
    args = ap.parse_args()
    scene = tune_scene(ra.load_preset("steel-string"), note_hz(args.note)).scene
    beam = scene.beam
    lm = linear_model(beam)
    w, Phi = lm.modes(2 * math.pi * BAND_HZ)
    modes = np.flatnonzero(w > 1e-6 * lm.omega_max)
    w, phi = w[modes], Phi[:, modes]
    dt = get_scheme("modal-leapfrog").default_step_s(beam)
    steps = int(args.seconds / dt)
    hop = max(1, int(round(1.0 / (48000 * dt))))
    # equal modal velocity in every mode, scaled to 1 mm/s peak: linear
    v = (phi @ np.ones(len(modes))).reshape(beam.nodes, 6)
    v0 = v * (1e-3 / np.abs(v[:, 3:]).max())
    t = dt * hop * np.arange(1, steps // hop + 1)
    Kmat = linear_model(untensioned(beam)).stiffness_sparse
    share = np.einsum("ik,ik->k", phi, Kmat @ phi) / w**2  # the material share of each mode's ω²
    alpha, eta = beam.loss_coefficients
    expect_kv = 0.5 * alpha + 0.5 * eta * share * w**2
    expect_modal = 0.5 * alpha + 0.5 * eta * w**2
    report = {"note": args.note, "length_m": beam.length_m, "dt_s": dt, "seconds": args.seconds, "modes": len(modes),
              "environment": environment()}  # fmt: skip
    print(f"note {args.note}: L = {beam.length_m:.4f} m, dt = {dt:.3e} s, {steps} steps, {len(modes)} modes below {BAND_HZ:g} Hz")
    for lossy in (False, True):
        b = beam if lossy else dataclasses.replace(beam, losses=None)
        a_nl, a_ml, a_old = run(b, dt, steps, hop, v0, modes, phi)
        peak, tail = np.abs(a_nl).max(), slice(-max(len(t) // 10, 2), None)
        tag = "losses on" if lossy else "losses off"
        rms = np.sqrt(np.mean(a_nl[tail] ** 2, axis=0))
        d_db, per_mode = {}, {}
        for name, x in (("modal-leapfrog", a_ml), ("old rates", a_old)):
            diff = a_nl - x
            d_db[name] = 20 * np.log10(np.abs(diff[tail]).max() / peak)
            per_mode[name] = 20 * np.log10(np.sqrt(np.mean(diff[tail] ** 2, axis=0)) / rms)
            print(f"\n{tag}, lgvi against {name}: largest modal difference in the last tenth {d_db[name]:.1f} dB of the peak")
        r_nl, r_ml, r_old = (fitted_rates(x, t, w) for x in (a_nl, a_ml, a_old))
        print(" f (Hz)   share  | rate lgvi  modal-lf  old | expected KV  old  | diff/mode new, old (dB)")
        rows = []
        for k in range(len(modes)):
            rows.append({"f_hz": w[k] / (2 * math.pi), "share": share[k], "rate_lgvi": r_nl[k], "rate_modal": r_ml[k],
                         "rate_old": r_old[k], "expected_kv": expect_kv[k], "expected_old": expect_modal[k],
                         "diff_db": per_mode["modal-leapfrog"][k], "diff_db_old": per_mode["old rates"][k]})  # fmt: skip
            if k % 2 == 0 or k < 4:
                print(f"{w[k] / (2 * math.pi):8.1f} {share[k]:7.4f} | {r_nl[k]:8.3f} {r_ml[k]:8.3f} {r_old[k]:8.3f} | "
                      f"{expect_kv[k]:8.3f} {expect_modal[k]:8.3f} | {per_mode['modal-leapfrog'][k]:7.1f} {per_mode['old rates'][k]:7.1f}")
        report[tag] = {"diff_db_of_peak": d_db, "modes": rows}
    with open(args.output, "w") as fh:
        json.dump(report, fh, indent=1)
    print(f"\nwrote {args.output}")


if __name__ == "__main__":
    main()
