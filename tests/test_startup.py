"""Start-up cost (issue 10): what a process compiles or loads, checked in a fresh
subprocess (this process has imported and compiled whatever other tests asked for).

Each compiled signature of a kernel costs its compile time in a cold process and a
cache load in a warm one, so a path asks for one signature per kernel; the figures are
in docs/performance.md §7.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import reissner_audio as ra

TREE = str(Path(ra.__file__).parents[1])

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
    out = subprocess.run([sys.executable, "-c", code + SIGNATURES], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "PYTHONPATH": TREE, **env})  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return eval(out.stdout.strip().splitlines()[-1])  # a dict literal printed by SIGNATURES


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
