"""``wav``: Round trips over PCM_16/24/32, FLOAT, DOUBLE and channel counts (1, 2, the preset's; 8 from
strictness 3, 64 from 7), exact ±1 included: PCM within 1 LSB, float exact; full-scale overshoot
clipped, counted, warned, never wrapped; NaN/Inf refused before the file is opened (an existing
target untouched); an interrupted (KeyboardInterrupt) or failing (OSError, RuntimeError) write, a
render_to_wav interrupted in the write or in the synthesis: no file, no temporary left."""
from __future__ import annotations

import contextlib
import dataclasses
import math
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ..errors import ReissnerError
from ._context import CheckResult, Context, _Tally


@contextlib.contextmanager
def _soundfile_write_raises(exc_type: type[BaseException], after_frames: int = 0):
    """Make ``soundfile.SoundFile.write`` write ``after_frames`` frames, then raise."""
    import soundfile as sf

    orig = sf.SoundFile.write

    def broken(self, data):
        if after_frames:
            orig(self, data[:after_frames])
        raise exc_type("validate: simulated interruption")

    sf.SoundFile.write = broken
    try:
        yield
    finally:
        sf.SoundFile.write = orig


def check_wav(ctx: Context) -> CheckResult:
    """WAV round trips, clipping without wrap, NaN refusal, atomic writes (as-is excerpt)."""
    from ..audio.wav_io import ClippingWarning

    tally = _Tally()
    rng = ctx.rng("wav")
    write, read = ctx.hooks.write_wav, ctx.hooks.read_wav
    fs = int(round(ctx.scene.render.sample_rate_hz))
    subtypes = {"PCM_16": 16, "PCM_24": 24, "PCM_32": 32, "FLOAT": None, "DOUBLE": None}
    chans = sorted({1, 2, len(ctx.scene.pickups)} | ({8} if ctx.strictness >= 3 else set()) | ({64} if ctx.strictness >= 7 else set()))
    worst_lsb = 0.0
    clipped_total = wrapped = 0
    with tempfile.TemporaryDirectory(prefix="reissner-validate-") as tmp:
        d = Path(tmp)

        def leftovers(keep: set[str] = frozenset()) -> list[str]:
            return sorted(p.name for p in d.iterdir() if p.name not in keep)

        # the render path: the preset's excerpt through render_to_wav
        excerpt = dataclasses.replace(ctx.scene, render=dataclasses.replace(ctx.scene.render, duration_s=ctx.excerpt_s, tail="cut"))
        res = ctx.hooks.render_to_wav(excerpt, d / "render.wav")
        y, r = read(d / "render.wav")
        lsb = 2.0**-23 if res.wav.subtype == "PCM_24" else 0.0
        # a FLOAT file holds float32: exact means the float32-rounded render, not its float64 values
        want = res.audio.astype(np.float32).astype(np.float64) if res.wav.subtype == "FLOAT" else res.audio
        err = float(np.abs(y - want).max()) if y.shape == res.audio.shape else math.inf
        tally.case(y.shape == res.audio.shape and r == fs and err <= lsb, f"render_to_wav round trip: error {err:.3g} ({res.wav.subtype})")
        (d / "render.wav").unlink()
        # round trips of full-scale noise with exact ±1 and near-full-scale values
        n = 2000 + 500 * ctx.strictness
        for c in chans:
            x = rng.uniform(-1, 1, (n, c))
            x[:8].flat[:8] = [1.0, -1.0, 1 - 2**-17, -(1 - 2**-17), 1e-12, -1e-12, 0.0, -0.0]
            for st_name, bits in subtypes.items():
                p = d / f"rt_{c}_{st_name}.wav"
                try:
                    rep = write(p, x, fs, st_name)
                    y, r = read(p)
                except Exception as exc:
                    tally.case(False, f"{st_name} × {c} ch: {type(exc).__name__}: {exc}")
                    continue
                if bits is None:
                    want = x.astype(np.float32).astype(np.float64) if st_name == "FLOAT" else x
                    ok = y.shape == x.shape and np.array_equal(y, want)
                    e = float(np.abs(y - want).max()) if y.shape == x.shape else math.inf
                else:
                    e = float(np.abs(y - x).max()) / 2.0 ** (1 - bits) if y.shape == x.shape else math.inf
                    worst_lsb = max(worst_lsb, e)
                    ok = e <= 1.0
                tally.case(ok and r == fs and rep.clipped_samples == 0, f"{st_name} × {c} ch: error {e:.3g}{' LSB' if bits else ''}")
                p.unlink()
        # overshoot: clipped, counted, never wrapped
        for st_name, bits in subtypes.items():
            x = np.concatenate([rng.uniform(1.0001, 4.0, 300), -rng.uniform(1.0001, 4.0, 300), rng.uniform(-1, 1, 400)])[:, None]
            over = int(np.count_nonzero(np.abs(x) > 1))
            p = d / f"over_{st_name}.wav"
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                rep = write(p, x, fs, st_name)
            y, _ = read(p)
            p.unlink()
            if bits is None:
                tally.case(rep.clipped_samples == 0 and np.allclose(y, x, rtol=1e-7), f"{st_name}: values above full scale not kept")
                continue
            big = np.abs(x[:, 0]) > 1
            wrap = int(np.count_nonzero((np.sign(y[big, 0]) != np.sign(x[big, 0])) | (np.abs(y[big, 0]) < 1 - 2.0 ** (2 - bits))))
            wrapped += wrap
            clipped_total += rep.clipped_samples
            warned = any(issubclass(x_.category, ClippingWarning) for x_ in w)
            tally.case(wrap == 0, f"{st_name}: {wrap} samples above full scale wrapped or not at full scale")
            tally.case(rep.clipped_samples == over and warned, f"{st_name}: {rep.clipped_samples} clipped reported of {over} (warning {warned})")
        # NaN / Inf refused before the file is opened
        for bad in (math.nan, math.inf, -math.inf):
            x = rng.uniform(-0.5, 0.5, (500, 2))
            x[123, 1] = bad
            for existing in (False, True):
                p = d / "bad.wav"
                if existing:
                    p.write_bytes(b"keep me")
                try:
                    write(p, x, fs, "PCM_24")
                    tally.case(False, f"{bad!r}: written")
                except ReissnerError:
                    kept = p.read_bytes() == b"keep me" if existing else not p.exists()
                    tally.case(kept and leftovers({"bad.wav"}) == [], f"{bad!r}: the target or a temporary was touched")
                except Exception as exc:
                    tally.case(False, f"{bad!r}: {type(exc).__name__}: {exc}")
                if p.exists():
                    p.unlink()
        # interrupted or failing writes leave no file (and an existing one untouched)
        x = rng.uniform(-0.5, 0.5, (20_000, 2))
        for exc_type in (KeyboardInterrupt, OSError, RuntimeError):
            for existing in (False, True):
                p = d / "cut.wav"
                if existing:
                    p.write_bytes(b"keep me")
                try:
                    with _soundfile_write_raises(exc_type, after_frames=5000):
                        write(p, x, fs, "PCM_16")
                    tally.case(False, f"interrupted write ({exc_type.__name__}) did not raise")
                except BaseException as exc:  # noqa: BLE001 - the interruption itself
                    if isinstance(exc, (SystemExit, GeneratorExit)):
                        raise
                    kept = p.read_bytes() == b"keep me" if existing else not p.exists()
                    expected = isinstance(exc, KeyboardInterrupt) if exc_type is KeyboardInterrupt else isinstance(exc, ReissnerError)
                    tally.case(kept and expected and leftovers({"cut.wav"}) == [],
                               f"interrupted write ({exc_type.__name__} → {type(exc).__name__}): file {'changed' if existing else 'left'} or leftovers {leftovers({'cut.wav'})}")  # fmt: skip
                if p.exists():
                    p.unlink()
        # ... through the render path: during the write, and during the synthesis
        p = d / "render_cut.wav"
        try:
            with _soundfile_write_raises(KeyboardInterrupt, after_frames=100):
                ctx.hooks.render_to_wav(excerpt, p)
            tally.case(False, "render_to_wav interrupted in the write did not raise")
        except KeyboardInterrupt:
            tally.case(not p.exists() and leftovers() == [], f"render_to_wav interrupted in the write left {leftovers()}")

        def interrupt(done: int, total: int) -> None:
            if done >= total // 2:
                raise KeyboardInterrupt

        try:
            ctx.hooks.render_to_wav(excerpt, p, progress=interrupt)
            tally.case(False, "render_to_wav interrupted in the synthesis did not raise")
        except KeyboardInterrupt:
            tally.case(not p.exists() and leftovers() == [], f"render_to_wav interrupted in the synthesis left {leftovers()}")
        except TypeError:  # a render_to_wav without progress (a replaced hook)
            pass
    figure = (f"{len(subtypes)} subtypes × channels {chans}: PCM error ≤ {worst_lsb:.2f} LSB, float exact; "
              f"{clipped_total} overshoots clipped, {wrapped} wrapped; NaN/Inf refused untouched; "
              f"{tally.cases} cases, {tally.failures} failed")  # fmt: skip
    return tally.result("wav", figure, f"as-is render of {ctx.excerpt_s:g} s through render_to_wav, then synthetic signals")
