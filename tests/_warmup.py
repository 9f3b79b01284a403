"""Compile the kernels the test suite runs into numba's on-disk cache, in groups.

``python3 tests/_warmup.py G`` runs the workloads of group ``G``: tiny runs through
the package's public paths (so they compile the very signatures the tests use, and
follow the kernels when those change). ``tests/conftest.py`` runs the groups in
parallel processes before a whole-suite run. The groups share no signature (two
processes compiling one would do the work twice; their cache saves are serialised, so
two signatures of one dispatcher lose no index entry) and are balanced by their cold CPU time, measured with
``benchmarks/suite_compile_log.py``. A workload that fails is reported, the others
still run, and the exit code is 1: the tests then compile what it missed.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
import traceback

SHORT = {"render.duration_s": 0.01}


def _flat_presets() -> list[str]:
    """The shipped presets that can run on SE(2) or are linear."""
    from reissner_audio.engine.planner import planar_equivalent
    from reissner_audio.presets.loader import list_presets, load_preset

    out = []
    for name, _ in list_presets():
        scene = load_preset(name)
        if scene.render.model != "nonlinear" or planar_equivalent(scene) is not None:
            out.append(name)
    return out


def render_3d_schemes() -> None:
    import reissner_audio as ra

    for scheme in ("lgvi", "lgvi-filtered"):
        ra.render("steel-bar", {**SHORT, "render.scheme": scheme})


def render_presets_auto() -> None:
    """Every preset as planned (3D, or ``lgvi-filtered`` after a 3D pilot run): after
    :func:`render_3d_schemes`, when group 1 has cached the SE(2) and linear kernels."""
    import reissner_audio as ra
    from reissner_audio.presets.loader import list_presets

    for name, _ in list_presets():
        ra.render(name, SHORT)


def render_flat_presets() -> None:
    """At a given oversampling: the automatic one would weigh ``lgvi-filtered`` by a 3D
    pilot run (engine/planner.py), which is group 0's kernel."""
    import reissner_audio as ra

    for name in _flat_presets():
        ra.render(name, {**SHORT, "render.oversample": 32})


def render_intrinsic_and_modal() -> None:
    import reissner_audio as ra

    ra.render("steel-bar", {**SHORT, "render.scheme": "intrinsic"})
    for scheme in ("modal", "modal-leapfrog"):
        ra.render("steel-bar", {**SHORT, "render.model": "linear", "render.scheme": scheme})


def filtered_without_stepping() -> None:
    """The 3D scheme's other kernels (the pilot's potential ratio, the diagnostics): after
    :func:`render_3d_schemes`, which compiled the filter solve (``_lgvi_kernels.filter_stresses``)
    that the potential ratio shares."""
    import reissner_audio as ra
    from reissner_audio.schemes.filtered import FilteredLieGroupScheme

    beam = ra.load_preset("steel-bar", {"beam.elements": 8}).beam
    s = FilteredLieGroupScheme(beam, 1.0 / 48_000)
    s.hidden_potential_ratio()
    s.diagnostics()


def live_synth() -> None:
    """A live Synth compiles the 3D scheme beside the planar one (``warm_3d``)."""
    import reissner_audio as ra

    synth = ra.Synth(ra.load_preset("steel-bar", {"beam.elements": 8}))
    synth.prepare(48_000, 256)
    synth.process(256)


def instrument(overrides: dict | None = None, preset: str = "glockenspiel-bar", note: int = 72) -> None:
    import reissner_audio as ra

    inst = ra.Instrument.from_preset(preset, {"beam.elements": 8, **(overrides or {})})
    inst.prepare(48_000, 256)
    inst.note_on(note, 100)
    for _ in range(8):
        inst.process(256)
    inst.close()


def instrument_linear() -> None:
    """The voice kernels without the 3D scheme (the nonlinear Instrument reaches it)."""
    instrument({"render.model": "linear"})


def instrument_held() -> None:
    """A held beam's KC voice (``_kc_kernels``): after :func:`instrument`, which compiled the
    3D live twin its synths warm too."""
    instrument(preset="pinned-strip", note=64)


def other_charts() -> None:
    """A non-Cayley chart (``exp``; ``mean4``/``mean6`` are the same signature): the planar
    filtered step, and the 3D ``lgvi`` step of the tests' fused-reference equivalence and of
    the mean6 presets' validation (``chart`` not None: a signature of its own, which both
    test workers compiled), after group 0 has cached the 3D callees."""
    import numpy as np

    import reissner_audio as ra
    from reissner_audio.schemes.lgvi import LieGroupScheme
    from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme

    beam = ra.load_preset("steel-bar", {"beam.elements": 8, "beam.strain_map": "exp"}).beam
    v = np.zeros((beam.nodes, 6))
    v[:, [2, 3, 4]] = 1e-3  # in-plane
    for cls in (PlanarFilteredScheme, LieGroupScheme):
        s = cls(beam, 1e-6)
        s.set_velocity(v)
        s.advance(2)


def stiffness_kernel() -> None:
    """The compiled stiffness forces the NumPy rows (``model/_rows.py``) are checked
    against (``_discrete.element_forces``; the package itself runs the rows)."""
    import numpy as np

    import reissner_audio as ra
    from reissner_audio.model._discrete import element_forces

    beam = ra.load_preset("steel-bar", {"beam.elements": 8}).beam
    q, r = np.zeros((beam.nodes, 4)), np.zeros((beam.nodes, 3))
    q[:, 0], r[:, 0] = 1.0, np.arange(beam.nodes) * beam.spacing_m
    hw = beam.spacing_m * beam.node_weights
    element_forces(q, r, beam.spacing_m, 1.0 / hw, beam.stiffness, beam.stress_free_strain, beam.strain_map_code,
                   np.zeros((beam.nodes, 6)))  # fmt: skip


#: Two groups, balanced by their cold CPU time. Group 0 compiles the 3D scheme first
#: (``lgvi_advance``, its sweeps and the filter solve, ~45 CPU s since session 7) and then what
#: reaches it (the filter's potential ratio, the planner's 3D pilot, 3D presets, a live Synth's
#: ``warm_3d``, the Instrument, whose nonlinear voices add ~30 s, a held one's KC voice ~15 s);
#: group 1 everything else, whose
#: shared kernels (SE(2) scheme, pickups, decimator, linear model, voices) are cached by the time
#: group 0 asks, and last the other charts' 3D signature (after group 0 has cached its callees).
#: A dispatcher compiled in both groups (a signature each) is safe: the cache saves are
#: serialised (:func:`_serialise_cache_saves`). Measured by ``benchmarks/warmup_times.py``
#: (per group and workload, and the dispatchers compiled in both groups).
GROUPS: tuple[tuple, ...] = (
    (render_3d_schemes, filtered_without_stepping, render_presets_auto, live_synth, instrument, instrument_held,
     stiffness_kernel),
    (render_flat_presets, render_intrinsic_and_modal, instrument_linear, other_charts),
)


def _serialise_cache_saves() -> None:
    """One cache save at a time across the groups (an ``flock``): a dispatcher that both
    groups compile (a signature each) then cannot lose an entry of its cache index, nor
    get one data file named for both (numba reads, extends and rewrites the index)."""
    import fcntl

    from numba.core.caching import IndexDataCacheFile

    path = os.path.join(tempfile.gettempdir(), f"reissner_audio-warmup-{os.getuid()}.lock")
    save = IndexDataCacheFile.save

    def locked_save(self, key, data):
        with open(path, "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                save(self, key, data)
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    IndexDataCacheFile.save = locked_save


def run(group: int) -> int:
    c0, w0 = time.process_time(), time.perf_counter()
    failed = []
    for work in GROUPS[group]:
        try:
            work()
        except Exception:  # reported; the tests compile what this one missed
            failed.append(work.__name__)
            traceback.print_exc()
    names = ", ".join(w.__name__ for w in GROUPS[group])
    print(f"group {group}: {time.process_time() - c0:.1f} CPU s, {time.perf_counter() - w0:.1f} s wall ({names})")
    if failed:
        print(f"group {group}: failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    _serialise_cache_saves()
    sys.exit(run(int(sys.argv[1])))
