"""Issue 15, item 3 on the tensioned string: at small amplitude a voice's linear tail is the
nonlinear scheme's (docs/instrument.md "Caveats"; docs/theory.md §7.2: Kelvin–Voigt damps
``C ε̇``, not the held tension)."""
from __future__ import annotations

import numpy as np

import reissner_audio as ra

FS, BLOCK = 48000, 480


def _render(switching: bool, seconds: float = 0.3) -> np.ndarray:
    # a pluck 100× below the preset's: the scheme is linear, so the two must agree
    over = {"excitation[0].displacement_m": 3e-5, "instrument.kc_shift_cents": 0.0}
    inst = ra.Instrument.from_preset("steel-string", over, voices=1, threads=1, switching=switching)
    inst.prepare(FS, BLOCK)
    inst.note_on(60, 100)
    n = int(seconds * FS)
    out = np.zeros((n, inst.n_channels))
    for start in range(0, n, BLOCK):
        inst.process(min(BLOCK, n - start), out=out[start:start + BLOCK])
    assert not switching or any(v.mode == "linear" for v in inst._voices.values())
    return out


def test_a_quiet_string_note_handed_to_the_linear_model_stays_the_full_schemes():
    """C4, switching against kept nonlinear: every sample after 0.1 s within −60 dB of the
    peak (it was −24 to −16.5 dB when the linear model damped the tension as a strain,
    ``α/2 + ηω²/2``: its high partials died up to 6.4/s too fast)."""
    full, switched = _render(False), _render(True)
    peak = np.abs(full).max()
    assert peak > 0.0
    diff_db = 20 * np.log10(np.abs(switched - full)[int(0.1 * FS):].max() / peak)
    assert diff_db < -60.0, diff_db
