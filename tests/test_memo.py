"""The on-disk memo of deterministic results (``reissner_audio/_memo.py``): a stored
result is bit for bit the computed one, the key sees every argument and setting it
depends on, and a bad cache is never an error."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from reissner_audio import _memo
from reissner_audio.model import linear
from reissner_audio.model._rows import element_forces as _rows_forces
from reissner_audio.model.beam import Beam, Material, Section


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache folder and an empty in-process memo."""
    monkeypatch.setenv("REISSNER_AUDIO_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(_memo, "_memory", {})
    return tmp_path


def counted():
    calls = []

    @_memo.memoised("test-count")
    def f(*args, **kwargs):
        calls.append(args)
        return 1.0 + len(calls)

    return f, calls


def test_a_stored_result_is_the_computed_one_bit_for_bit(cache):
    """The planner's in-plane partials of a small bar: computed and stored, then read
    back in a 'new process' (the in-process memo emptied), equal to a fresh computation
    to the bit; the arrays handed out are copies (a caller's edit does not reach the memo)."""
    from reissner_audio.engine.planner import _band_partials

    beam = Beam(0.3, Section.rectangle(0.02, 0.005), Material.steel(), 8)
    first = _band_partials(beam, 20000.0, True)
    assert len(list(cache.glob("band-partials-*.npy"))) == 1
    _memo._memory.clear()
    again = _band_partials(beam, 20000.0, True)
    fresh = _band_partials.__wrapped__(beam, 20000.0, True)
    assert first.tobytes() == again.tobytes() == fresh.tobytes() and len(fresh) > 3
    again[:] = 0.0
    assert _band_partials(beam, 20000.0, True).tobytes() == fresh.tobytes()
    w = linear.LinearModel(beam).omega_max
    assert w == linear.LinearModel.omega_max_of.__wrapped__(linear.LinearModel(beam)) and isinstance(w, float)


def test_the_key_sees_every_argument(cache):
    """Equal arguments hit; a float one ulp away, −0.0 against 0.0, an int against a
    float, one array element, a dataclass field each compute again."""
    f, calls = counted()
    beam = Beam(0.3, Section.rectangle(0.02, 0.005), Material.steel(), 8)
    x = np.linspace(0.0, 1.0, 5)
    args = [(0.1,), (math.nextafter(0.1, 1.0),), (0.0,), (-0.0,), (1,), (1.0,), (x,), (np.where(np.arange(5) == 2, np.nextafter(x, 2.0), x),),
            (beam,), (dataclasses.replace(beam, elements=9),)]  # fmt: skip
    for a in args:
        f(*a)
    assert len(calls) == len(args)
    for a in args:
        f(*a)
    assert len(calls) == len(args)  # all hits now
    f(beam, flag=True)
    assert len(calls) == len(args) + 1


def test_the_key_sees_the_module_settings_a_result_depends_on(cache, monkeypatch):
    """A model's highest frequency beyond the dense limit is the certified one, not the
    dense one stored before the limit was lowered (``model_settings`` is in the key)."""
    beam = Beam(0.3, Section.rectangle(0.02, 0.005), Material.steel(), 12)
    dense = linear.LinearModel(beam).omega_max
    monkeypatch.setattr(linear, "DENSE_MAX_ELEMENTS", 8)
    certified = linear.LinearModel(beam).omega_max
    assert certified != dense and dense <= certified <= dense * (1 + 1e-10)


def test_an_argument_it_cannot_encode_is_computed_every_time(cache):
    f, calls = counted()
    f(lambda: 0)
    f(lambda: 0)
    assert len(calls) == 2 and not list(cache.iterdir())


def test_a_bad_or_absent_cache_is_not_an_error(cache, monkeypatch):
    """A truncated entry is computed again (and replaced); a cache 'folder' that is a
    file, or the cache turned off, stores nothing and still answers."""
    f, calls = counted()
    assert f(3.0) == 2.0
    (entry,) = cache.glob("test-count-*.npy")
    entry.write_bytes(b"\x93NUMPY garbage")
    _memo._memory.clear()
    assert f(3.0) == 3.0 and len(calls) == 2
    _memo._memory.clear()
    assert f(3.0) == 3.0 and len(calls) == 2  # the replaced entry
    blocker = cache / "a-file"
    blocker.write_text("")
    for where in (str(blocker), "off"):
        monkeypatch.setenv("REISSNER_AUDIO_CACHE_DIR", where)
        _memo._memory.clear()
        n = len(calls)
        assert f(4.0) == n + 2.0 and len(calls) == n + 1
    assert blocker.read_text() == ""


def test_the_cache_is_bounded(cache, monkeypatch):
    monkeypatch.setattr(_memo, "MAX_ENTRIES", 4)
    monkeypatch.setattr(_memo, "MAX_MEMORY_ENTRIES", 3)
    f, calls = counted()
    for i in range(10):
        f(float(i))
    assert 1 <= len(list(cache.glob("*.npy"))) <= 4 and len(_memo._memory) <= 3
    for name in list(cache.glob("*.npy")):
        name.unlink()

    @_memo.memoised("test-large")
    def large(n):
        return np.arange(float(n))

    assert large(_memo.MAX_ENTRY_BYTES // 8 + 1).size == _memo.MAX_ENTRY_BYTES // 8 + 1  # too large for the disk
    assert not list(cache.glob("*.npy")) and large(2).tolist() == [0.0, 1.0] and list(cache.glob("*.npy"))


def test_the_environment_is_in_the_key(monkeypatch):
    """A setting that changes compiled code (NUMBA_OPT) is another environment."""
    _memo.environment_digest.cache_clear()
    before = _memo.environment_digest()
    monkeypatch.setenv("NUMBA_OPT", "0")
    _memo.environment_digest.cache_clear()
    try:
        assert _memo.environment_digest() != before
    finally:
        monkeypatch.undo()
        _memo.environment_digest.cache_clear()
    assert _memo.environment_digest() == before


def test_nothing_is_kept_when_a_module_changed_since_the_import(cache, monkeypatch):
    """A module file newer than the package's import is not the code that runs: the
    result is computed each time and nothing is stored under the new stamps."""
    monkeypatch.setattr(_memo, "_IMPORTED_NS", 0)  # every file looks modified since
    _memo.environment_digest.cache_clear()
    try:
        assert _memo.environment_digest() is None
        f, calls = counted()
        f(5.0)
        f(5.0)
        assert len(calls) == 2 and not list(cache.iterdir())
    finally:
        monkeypatch.undo()
        _memo.environment_digest.cache_clear()


def test_a_stored_dense_decomposition_is_the_computed_one_and_a_replaced_function_computes_afresh(cache, monkeypatch):
    """The dense modes read back from disk (a new model, the in-process memo emptied) are
    bit for bit the direct decomposition, read-only; replacing a function the model is
    computed with (as a test does) is another key."""
    beam = Beam(0.3, Section.rectangle(0.02, 0.005), Material.steel(), 6)
    direct = linear.LinearModel(beam)._dense_modes_now(None)
    linear.LinearModel(beam).modes()
    _memo._memory.clear()
    w, V = linear.LinearModel(beam).modes()
    assert w.tobytes() == direct[0].tobytes() and V.tobytes() == direct[1].tobytes()
    assert not w.flags.writeable and not V.flags.writeable
    calls = []

    def forces(*args):
        calls.append(1)
        return _rows_forces(*args)

    monkeypatch.setattr(linear, "element_forces", forces)
    linear.LinearModel(beam).modes()
    assert calls  # computed, not read back


def test_the_planners_filter_beta_is_kept_as_a_tuple_of_the_computed_floats(cache):
    """``planner.best_filter_beta`` (``as_tuple``): stored, then read back in a 'new process'
    (the in-process memo emptied) as a tuple of Python floats equal to a fresh computation
    to the bit; another partial's ``z`` computes again."""
    from reissner_audio.engine.planner import best_filter_beta

    z, other = np.array([0.3, 0.9, 1.7]), np.array([0.2, -0.4, 0.1])
    first = best_filter_beta(z, other)
    assert len(list(cache.glob("best-filter-beta-*.npy"))) == 1
    _memo._memory.clear()
    again = best_filter_beta(z, other)
    fresh = best_filter_beta.__wrapped__(z, other)
    assert type(again) is tuple and all(type(v) is float for v in again), again
    assert [v.hex() for v in first] == [v.hex() for v in again] == [v.hex() for v in fresh]
    best_filter_beta(np.array([0.3, 0.9, 1.8]), other)
    assert len(list(cache.glob("best-filter-beta-*.npy"))) == 2


def test_the_filters_chains_read_back_are_scipys_components_in_reverse_cuthill_mckee_order(cache):
    """``filtered._chains`` (its order memoised on the nonzero pattern): on a straight
    bar's filter (four chains) and on a random symmetric pattern (more components than
    lanes, merged), computed and read back in a 'new process', each equal to SciPy's
    connected components and reverse Cuthill–McKee order taken here."""
    import scipy.sparse
    import scipy.sparse.csgraph

    from reissner_audio.schemes import filtered

    beam = Beam(0.3, Section.rectangle(0.02, 0.005), Material.steel(), 7)
    A, _ = filtered.filter_operator(beam, 1e-5)
    rng = np.random.default_rng(3)
    R = (rng.random((40, 40)) < 0.015).astype(float)  # 17 components, 8 chains
    R = R + R.T + np.eye(40)
    for M in (A, R):
        n, labels = scipy.sparse.csgraph.connected_components(scipy.sparse.csr_matrix(M != 0), directed=False)
        groups = sorted((np.flatnonzero(labels == c) for c in range(n)), key=len)
        while len(groups) > filtered.LANES // 2:
            groups = sorted([np.concatenate(groups[:2]), *groups[2:]], key=len)
        want = [g[scipy.sparse.csgraph.reverse_cuthill_mckee(scipy.sparse.csr_matrix(M[np.ix_(g, g)]), symmetric_mode=True)]
                for g in groups]  # fmt: skip
        computed = filtered._chains(M)
        _memo._memory.clear()
        read = filtered._chains(M)
        assert any(p.name.startswith("filter-chains-") for p in cache.iterdir())
        for got in (computed, read):
            assert len(got) == len(want) and all(np.array_equal(g, w) and g.dtype == w.dtype for g, w in zip(got, want))


def test_a_stored_elastic_compliance_is_the_computed_one_and_the_modal_sum(cache):
    """``LinearModel.elastic_compliance`` (memoised: a held beam's preset load solves it):
    computed and stored, read back in a 'new process', bit for bit a fresh solve; another
    load is another entry; and the value is ``Σ (φᵀf)²/ω²`` over the dense elastic modes."""
    from reissner_audio.model.beam import Boundary

    beam = Beam(0.3, Section.rectangle(0.02, 0.005), Material.steel(), 8, boundary=Boundary("pinned", "clamped"))
    lm = linear.LinearModel(beam)
    f = np.zeros(6 * beam.nodes)
    f[6 * 4 + 4] = 1.0  # a unit force along e2 at the middle node
    first = lm.elastic_compliance(f)
    _memo._memory.clear()
    again = linear.LinearModel(beam).elastic_compliance(f)
    fresh = linear.LinearModel.elastic_compliance.__wrapped__(lm, f)
    assert first.hex() == again.hex() == fresh.hex()
    g = f.copy()
    g[6 * 4 + 4], g[6 * 3 + 5] = 0.0, 1.0
    assert lm.elastic_compliance(g) != first
    assert len(list(cache.glob("elastic-compliance-*.npy"))) == 2
    w, V = lm.modes(math.inf)
    el = w > 1e-6 * w.max()
    assert math.isclose(first, float(np.sum((V[:, el].T @ f) ** 2 / w[el] ** 2)), rel_tol=1e-9)
