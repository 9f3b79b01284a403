"""Start-up cost (issue 10): what a process compiles or loads, checked in a fresh
subprocess (this process has imported and compiled whatever other tests asked for).

Each compiled signature of a kernel costs its compile time in a cold process and a
cache load in a warm one, so a path asks for one signature per kernel; the figures are
in docs/performance.md §7.
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from _child import child_literal

#: Every package dispatcher that holds a signature, and how many (printed by the child).
SIGNATURES = """
import sys, numba.core.registry as reg
counts = {}
for name, mod in list(sys.modules.items()):
    if name.startswith("reissner_audio"):
        for attr, f in vars(mod).items():
            if isinstance(f, reg.CPUDispatcher) and f.signatures and f.py_func.__module__ == name:
                counts[name + "." + attr] = len(f.signatures)
print(repr(counts))
"""


def _child(code: str, **env: str) -> dict:
    return child_literal(code + SIGNATURES, **env)  # the dict printed by SIGNATURES


def test_a_planar_render_asks_one_signature_per_kernel_and_no_voice():
    """``render steel-bar`` (planar, free-free, no hammer): each kernel it runs in one
    signature, none of another scheme's, and the Instrument's voice modules not
    imported (a Synth that does not switch models never needs them)."""
    code = ("import sys, reissner_audio as ra; ra.render('steel-bar', {'render.duration_s': 0.01, 'beam.elements': 8}); "
            "assert 'reissner_audio.engine.voice' not in sys.modules, 'voice imported'; ")
    counts = _child(code)
    ran = {"audio._excitation_kernels.one_minus_cosine_cells", "schemes._planar_kernels.planar_advance",
           "audio._pickup_kernels.pickup_signals", "audio._decimate_kernels.decimate_block"}  # fmt: skip
    assert {"reissner_audio." + k for k in ran} <= set(counts), counts
    assert all(n == 1 for n in counts.values()), counts
    assert not [k for k in counts if "_lgvi_kernels" in k or "_intrinsic" in k or "_modal" in k or "_filtered" in k], counts


def test_mean_chart_kernels_compile_one_element_strain():
    """The 3D diagnostics and the kernel node forces of a ``"mean4"`` beam compile
    ``element_strain`` once: the coupling's energy passes the scene's chart code on
    and the mean chart's two parts come from ``chart_strains``, not from calls with the
    constants ``MEAN``, ``CAYLEY``, ``EXP`` (a literal argument is a signature of its
    own). An empty cache, so the compilation (not a cache load, which skips the
    callees) is what is counted."""
    code = ("import numpy as np; from reissner_audio.model.beam import Beam, Section, Material, rest_configuration; "
            "from reissner_audio.model._discrete import element_forces; "
            "from reissner_audio.schemes.lgvi import LieGroupScheme; "
            "b = Beam(0.5, Section.circle(0.005), Material.steel(), 4, strain_map='mean4'); "
            "d = LieGroupScheme(b, 1e-6).diagnostics(); assert abs(d.energy_j) < 1e-12, d; "
            "q, r = rest_configuration(b); f = np.ones((b.nodes, 6)); "
            "element_forces(q, r, b.spacing_m, np.ones(b.nodes), np.ones(6), np.array([0, 0, 0, 1.0, 0, 0]), b.strain_map_code, f); "
            "assert np.abs(f).max() < 1e-9, f; ")  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        counts = _child(code, NUMBA_CACHE_DIR=cache)
    assert counts.get("reissner_audio.model._discrete.element_strain") == 1, counts
    assert counts.get("reissner_audio.model._discrete.mean4_energy") == 1, counts
    assert counts.get("reissner_audio.model._discrete.element_forces") == 1, counts


#: Modules a CLI render of a planar preset never runs: the Instrument's voices and their
#: kernels, the studies, validation and batch layers, and the optional or heavy packages.
NOT_ON_A_RENDER = (
    "reissner_audio.engine.voice", "reissner_audio.engine.kc_voice", "reissner_audio.engine.carried",
    "reissner_audio.engine._kc_kernels", "reissner_audio.engine._carried_kernels", "reissner_audio.engine._voice_kernels",
    "reissner_audio.engine.instrument", "reissner_audio.studies", "reissner_audio.validate", "reissner_audio.batch",
    "tqdm", "matplotlib", "mido", "dask", "distributed",
)  # fmt: skip


def test_a_cli_render_imports_nothing_it_does_not_run():
    """``reissner-audio render`` of the steel bar imports none of :data:`NOT_ON_A_RENDER`
    (each costs its import, and its compilation from source where no bytecode is kept),
    and the progress bar, asked for with stderr not a terminal, imports no tqdm."""
    code = ("import os, sys, tempfile; from reissner_audio.cli.main import main; from reissner_audio.cli._common import _progress_bar; "
            "out = os.path.join(tempfile.mkdtemp(), 'x.wav'); "
            "assert main(['render', 'steel-bar', '-q', '-o', out, '--set', 'render.duration_s=0.01', '--set', 'beam.elements=8']) == 0; "
            "assert os.path.getsize(out) > 44; "
            "assert _progress_bar('render', True) == (None, None); "
            f"bad = sorted(m for m in sys.modules if m in {NOT_ON_A_RENDER!r} or m.startswith(tuple(p + '.' for p in {NOT_ON_A_RENDER!r}))); "
            "assert not bad, bad; ")  # fmt: skip
    _child(code)


def test_a_kernel_makes_its_cache_at_its_first_call_and_a_second_process_loads_it():
    """``_numba.kernel`` defers numba's per-dispatcher cache set-up to the first call (an
    imported, never-run kernel makes none) and caches as ``cache=True`` does: a first
    process compiles and saves, a second one loads."""
    code = ("import numpy as np; from reissner_audio.audio import _decimate_kernels as d, _filter_kernels as f; "
            "assert d.decimate_block._cache._cache is None and f.biquad_inplace._cache._cache is None; "
            "x = np.ones((4, 1)); f.biquad_inplace(x, 4, np.array([0.5, 0.0, 0.0, 0.0, 0.0]), np.zeros((1, 2))); "
            "assert x.ravel().tolist() == [0.5] * 4, x; "
            "assert d.decimate_block._cache._cache is None and f.biquad_inplace._cache._cache is not None; "
            "s = f.biquad_inplace.stats; print(repr({'hits': sum(s.cache_hits.values()), 'misses': sum(s.cache_misses.values())})); ")  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        runs = [child_literal(code, NUMBA_CACHE_DIR=cache) for _ in range(2)]
        assert any(p.suffix == ".nbi" for p in Path(cache).rglob("*")), list(Path(cache).rglob("*"))
    assert runs == [{"hits": 0, "misses": 1}, {"hits": 1, "misses": 0}], runs


def test_a_kernel_whose_source_changed_since_its_import_is_not_cached(tmp_path, monkeypatch):
    """The deferred cache is made only if the source file is the one imported (numba's
    stamp: modification time and size); else the kernel runs uncached, so code compiled
    from the old source is never stored under the new file's stamp."""
    import importlib

    from reissner_audio import _numba

    (tmp_path / "startup_kernel_mod.py").write_text(
        "from reissner_audio._numba import kernel\n\n\n@kernel\ndef one(x):\n    return x + 1.0\n\n\n@kernel\ndef two(x):\n    return x + 2.0\n"
    )  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("startup_kernel_mod")
    try:
        assert mod.one(1.0) == 2.0 and type(mod.one._cache._cache).__name__ == _numba._CACHE_CLASS.__name__
        path = tmp_path / "startup_kernel_mod.py"
        st = path.stat()
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
        assert mod.two(1.0) == 3.0 and type(mod.two._cache._cache).__name__ == "NullCache"
    finally:
        sys.modules.pop("startup_kernel_mod", None)


def _planar_step_callees(cls, monkeypatch) -> set[str]:
    """The globals that ``planar_advance``'s IR still reaches after numba's dead-branch
    pruning on the argument types a ``cls`` scheme passes (numba's front end only:
    nothing compiled), i.e. what its signature compiles."""
    from numba import typeof
    from numba.core import ir
    from numba.core.analysis import compute_cfg_from_blocks, dead_branch_prune
    from numba.core.compiler import run_frontend

    from reissner_audio.model.beam import Beam, Material, Section
    from reissner_audio.schemes import planar
    from reissner_audio.schemes._planar_kernels import planar_advance

    seen = []
    monkeypatch.setattr(planar, "planar_advance", lambda *a: seen.append(a) or (-1, -1))
    cls(Beam(0.3, Section.rectangle(0.02, 0.005), Material.steel(), 6), 1e-6).advance(1)
    func_ir = run_frontend(planar_advance.py_func)
    dead_branch_prune(func_ir, [typeof(a) for a in seen[0]])
    live = set(func_ir.blocks) - set(compute_cfg_from_blocks(func_ir.blocks).dead_nodes())
    return {st.value.name for k in live for st in func_ir.blocks[k].body
            if isinstance(st, ir.Assign) and isinstance(st.value, (ir.Global, ir.FreeVar))}  # fmt: skip


def test_each_planar_scheme_compiles_only_its_own_stress_sweep(monkeypatch):
    """``"lgvi-planar-filtered"`` prunes the unfiltered Cayley sweep (its ``plain`` argument
    is None: numba resolves an array ``f_run`` to no constant, so ``f_run is not None`` alone
    pruned nothing), and ``"lgvi-planar"`` the filtered one."""
    from reissner_audio.schemes.planar import PlanarLieGroupScheme
    from reissner_audio.schemes.planar_filtered import PlanarFilteredScheme

    sweeps = {"cayley_sweep", "element_sweep_other", "filtered_sweep_p"}
    assert _planar_step_callees(PlanarFilteredScheme, monkeypatch) & sweeps == {"filtered_sweep_p"}
    assert _planar_step_callees(PlanarLieGroupScheme, monkeypatch) & sweeps == {"cayley_sweep"}


def test_a_warm_render_imports_no_scipy_subpackage_and_no_numba_registry(tmp_path):
    """A second render of the steel bar (numba's cache and the memo filled by the first)
    loads its kernels without numba's typing and lowering registries (``numba.np.arraymath``,
    which imports ``scipy.linalg``) and calls no SciPy, so it imports no SciPy subpackage
    (each import of one costs 0.2-0.3 s: ``array_api_compat``); the same WAV both times."""
    code = ("import hashlib, os, sys, reissner_audio as ra; "
            "r = ra.render('steel-bar', {'render.duration_s': 0.01, 'beam.elements': 8}); "
            "bad = sorted(m for m in sys.modules if m.startswith(('scipy.linalg', 'scipy.sparse', 'scipy.optimize', 'scipy.signal', 'numba.np.arraymath'))); "
            "s = ra.schemes._planar_kernels.planar_advance.stats; "
            "print(repr((bad, sum(s.cache_hits.values()), hashlib.sha256(r.audio.tobytes()).hexdigest()))); ")  # fmt: skip
    memo = str(tmp_path / "memo")
    first = child_literal(code, REISSNER_AUDIO_CACHE_DIR=memo)
    bad, hits, digest = child_literal(code, REISSNER_AUDIO_CACHE_DIR=memo)
    assert hits == 1 and bad == [], (bad, hits)
    assert digest == first[2]


#: A kernel that allocates (numba's runtime) and one that calls it (compiled after the load).
_LOAD_KERNELS = '''
import numpy as np
from reissner_audio._numba import kernel


@kernel
def filled(x):
    out = np.empty(3)
    out[:] = x + 1.0
    return out


@kernel
def doubled(x):
    return 2.0 * filled(x)
'''


def test_a_kernel_loaded_without_numbas_registries_runs_and_a_later_compile_still_types(tmp_path):
    """``_numba._LoadingCache``: a kernel loaded from the cache in a fresh process (its
    runtime set up, numba's typing and lowering registries not installed) allocates and
    returns an array; a kernel compiled afterwards in the same process, which calls it,
    compiles (numba installs the registries for it) and gives (x + 1) 2."""
    (tmp_path / "load_kernel_mod.py").write_text(_LOAD_KERNELS)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import load_kernel_mod as m; "
            "a = m.filled(2.0).tolist(); loaded = sum(m.filled.stats.cache_hits.values()); "
            "registries = 'numba.np.arraymath' in sys.modules; "
            "b = m.doubled(2.0).tolist() if sys.argv[2] == 'both' else None; "
            "print(repr((a, loaded, registries, b)))")  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        first = child_literal(code, str(tmp_path), "one", NUMBA_CACHE_DIR=cache)
        second = child_literal(code, str(tmp_path), "both", NUMBA_CACHE_DIR=cache)
    assert first == ([3.0, 3.0, 3.0], 0, True, None), first  # compiled: numba installed its registries
    assert second == ([3.0, 3.0, 3.0], 1, False, [6.0, 6.0, 6.0]), second


def test_a_cache_load_that_fails_without_the_registries_retries_after_refreshing_them(tmp_path, monkeypatch):
    """``_numba._LoadingCache.load_overload``: a load that raises without numba's typing and
    lowering registries is retried once after ``target_context.refresh()`` (numba's own load)."""
    from reissner_audio import _numba

    (tmp_path / "retry_kernel_mod.py").write_text("def one(x):\n    return x + 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import retry_kernel_mod

    calls = []

    class Context:
        def refresh(self):
            calls.append("refresh")

    def load(self, sig, target_context):
        calls.append("load")
        if "refresh" not in calls:
            raise KeyError("a typing registry's member")
        return "overload"

    monkeypatch.setattr(_numba, "rtsys", type("Runtime", (), {"initialize": staticmethod(lambda ctx: None)}))
    monkeypatch.setattr(_numba._LoadingCache, "_load_overload", load)
    try:
        cache = _numba._LoadingCache(retry_kernel_mod.one)
        assert cache.load_overload(None, Context()) == "overload"
    finally:
        sys.modules.pop("retry_kernel_mod", None)
    assert calls == ["load", "refresh", "load"]


def test_lazy_scipy_imports_its_subpackages_at_the_first_attribute_read():
    """``_lazy.lazy_scipy``: nothing imported until an attribute is read; then every listed
    subpackage, and the attribute is SciPy's own."""
    code = ("import sys; from reissner_audio._lazy import lazy_scipy; "
            "s = lazy_scipy('scipy.sparse', 'scipy.sparse.csgraph'); before = 'scipy.sparse' in sys.modules; "
            "f = s.sparse.csgraph.connected_components; import scipy.sparse.csgraph as g; "
            "print(repr((before, f is g.connected_components, 'scipy.sparse.csgraph' in sys.modules)))")  # fmt: skip
    assert child_literal(code) == (False, True, True)

