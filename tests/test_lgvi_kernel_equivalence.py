"""The sweep-structured kernel ``_lgvi_kernels.lgvi_advance`` against the fused
single-pass kernel it replaced (kept verbatim in ``tests/_lgvi_reference_kernel.py``).

The restructuring must not change a single bit: every node sees the same floating-point
operations in the same order. So after thousands of large-amplitude steps with losses,
loads, moments, hammers and recording, for every boundary combination and both strain
maps, the state, the hammers' state and the records are ``np.array_equal`` to the
reference's; a blow-up is reported at the same (step, node) and leaves the same state.
"""
from __future__ import annotations

import itertools
import zlib

import numpy as np
import pytest

import _lgvi_reference_kernel as ref
import reissner_audio as ra
from reissner_audio.model import lie
from reissner_audio.audio.excitation import Hammer
from reissner_audio.model.loads import LoadMap
from reissner_audio.schemes.lgvi import LieGroupScheme

SOFT = ra.Material(1200.0, 5e6, 0.45)  # rubbery: large rotations at modest forces
BCS = ("free", "clamped", "pinned")
STATE = ("q", "r", "xi", "strain_prev")


class Reference:
    """The reference kernel driven with a scheme's parameters and node-load scratch."""

    def __init__(self, s: LieGroupScheme) -> None:
        self.s = s

    def advance(self, n_steps, signals, rec_out):
        s, b = self.s, self.s.beam
        out = ref.lgvi_advance(
            s.q, s.r, s.xi, s.strain_prev, s._node_force, s._node_loaded,
            n_steps, s.dt_s, b.spacing_m, s._inv_hw, s._J, s._C, s._eps0,
            s._kv_over_dt, s._drag, s._bc[0], s._bc[1], s.n_iter, b.strain_map_code,
            s.loads.node, s.loads.vec, s.loads.chan, signals,
            s.step_count, s.ham_node, s.ham_w, s.ham_dir, s.ham_par, s.ham_state,
            s.record_nodes, rec_out,
        )  # fmt: skip
        return _finish(s, n_steps, out)


def _finish(s, n_steps, out):
    step, node = out
    s.step_count += n_steps if step < 0 else step
    return step, node


def new_advance(s: LieGroupScheme, n_steps, signals, rec_out):
    return _finish(s, n_steps, s._advance(n_steps, signals, rec_out))


def make_beam(n_el, left, right, strain_map, losses):
    held = left != "free" and right != "free"
    return ra.Beam(
        0.5, ra.Section.rectangle(0.012, 0.006), SOFT, elements=n_el,
        boundary=ra.Boundary(left, right, tension_n=5.0 if held else 0.0),
        losses=ra.Losses(1.5, 0.3) if losses else None, strain_map=strain_map,
        curvature_per_m=(0.5, 1.0, -1.5), inertia_lumping="point",  # the reference's lumping
    )  # fmt: skip


def random_state(beam: ra.Beam, rng, amp=1.0):
    """A random smooth configuration turned and bent through tens of degrees (plus a
    little random shear and stretch per element), and random velocities."""
    n = beam.nodes
    h = beam.spacing_m
    s = np.linspace(0.0, 1.0, n)
    q = np.zeros((n, 4))
    r = np.zeros((n, 3))
    q[0] = rng.normal(size=4)
    q[0] /= np.linalg.norm(q[0])
    r[0] = rng.normal(scale=0.01, size=3)
    c = rng.normal(size=(2, 3))
    for j in range(n - 1):
        kappa = (c[0] + c[1] * np.sin(4 * s[j])) * 1.2 * amp / beam.length_m  # total ~ 1–2 rad
        x = h * np.array([*kappa, 1.0, 0.0, 0.0]) + h * rng.normal(scale=2e-3, size=6) * [0, 0, 0, 1, 1, 1]
        t = lie.cay_s(*x)
        q[j + 1] = lie.qmul_s(*q[j], *t[:4])
        r[j + 1] = r[j] + np.array(lie.qrot_s(*q[j], *t[4:]))
    c = rng.normal(size=(3, 6))
    v = c[0] + np.outer(s, c[1]) + np.outer(s**2, c[2]) + 0.05 * rng.normal(size=(n, 6))
    v[:, :3] *= 8.0 * amp  # rad/s
    v[:, 3:] *= 0.5 * amp  # m/s
    return q, r, v


def setup_pair(beam, dt, n_iter, rng, check_stability=True, amp=1.0):
    """Two identical schemes (new kernel, reference kernel) on one random scene."""
    q, r, v = random_state(beam, rng, amp)
    lm = LoadMap.empty()
    L = beam.length_m
    lm.add(beam, 0.37 * L, tuple(rng.normal(size=3) * 0.03 * amp), 0, moment_nm=tuple(rng.normal(size=3) * 1e-4 * amp))
    lm.add(beam, 0.61 * L, (0.0, 0.0, 0.0), 1, width_m=0.2 * L, moment_nm=tuple(rng.normal(size=3) * 2e-4 * amp))
    lm.add(beam, L, tuple(rng.normal(size=3) * 0.02 * amp), 1)  # the right end node (held or not)
    lm.add(beam, 0.0, tuple(rng.normal(size=3) * 0.02 * amp), 0, moment_nm=(1e-4 * amp, 0.0, -1e-4 * amp))  # the left end node
    hammers = [
        Hammer(time_s=40 * dt, position_m=0.23 * L, direction=tuple(rng.normal(size=3)), mass_kg=0.002,
               speed_m_s=1.0, stiffness=1e5, name="h1"),
        Hammer(time_s=300 * dt, position_m=min(3 * beam.spacing_m, 0.8 * L), direction=(0.0, 0.6, 0.8),
               mass_kg=0.001, speed_m_s=0.7, stiffness=3e4, exponent=2.5, name="h2"),
    ]  # fmt: skip
    rec = np.unique(np.concatenate([[0, beam.nodes - 1], rng.integers(0, beam.nodes, 4)]))
    pair = []
    for _ in range(2):
        s = LieGroupScheme(beam, dt, n_iter=n_iter, check_stability=check_stability)
        s.set_configuration(q, r)
        s.set_velocity(v)
        s.set_loads(lm)
        s.set_hammers(hammers)
        s.set_recording(rec)
        pair.append(s)
    return pair[0], Reference(pair[1])


def signals(rng, n):
    t = np.arange(n)
    return np.vstack([np.sin(t / 37.0 + rng.uniform(0, 6)) * (1 + rng.normal(size=n) * 0.1),
                      np.where((t // 150) % 2 == 0, 1.0, -0.5) * rng.uniform(0.5, 1.5)])  # fmt: skip


def assert_same(a: LieGroupScheme, b: LieGroupScheme, what=""):
    for key in STATE:
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), (what, key)
    assert np.array_equal(a.ham_state, b.ham_state, equal_nan=True), (what, "ham_state")
    assert a.step_count == b.step_count, what


def run_both(s_new, r_ref, chunks, rng):
    for n in chunks:
        sig = signals(rng, n)
        k = len(s_new.record_nodes)
        rec_new, rec_ref = np.full((n, k, 13), 7.0), np.full((n, k, 13), 7.0)
        got = new_advance(s_new, n, sig, rec_new)
        want = r_ref.advance(n, sig, rec_ref)
        assert got == want
        assert np.array_equal(rec_new, rec_ref, equal_nan=True)
        assert_same(s_new, r_ref.s)
        assert np.array_equal(s_new._node_force, r_ref.s._node_force)
        if want[0] >= 0:
            return want
    return -1, -1


CASES = [
    (left, right, sm, losses)
    for left, right in itertools.product(BCS, BCS)
    for sm in ("cayley", "exp")
    for losses in (True, False)
]


@pytest.mark.parametrize("left,right,strain_map,losses", CASES)
def test_bit_identical_to_the_reference_kernel(left, right, strain_map, losses):
    seed = zlib.crc32(f"{left} {right} {strain_map} {losses}".encode())
    rng = np.random.default_rng(seed)
    for n_el, n_iter in ((11, 8), (2, 3), (21, 2)):
        beam = make_beam(n_el, left, right, strain_map, losses)
        dt = 0.5 * LieGroupScheme.stability_limit_s(beam)
        # a two-element beam is a coarse, stiff mesh: a gentler scene keeps it stable
        s_new, r_ref = setup_pair(beam, dt, n_iter, rng, amp=1.0 if n_el > 2 else 0.2)
        q0 = s_new.q.copy()
        assert run_both(s_new, r_ref, (700, 1, 1299), rng) == (-1, -1)
        assert s_new.step_count == 2000
        # large amplitude: the sections turned by tens of degrees while stepping
        if n_el > 2:
            dots = np.abs(np.sum(s_new.q * q0, axis=1)).clip(0, 1)
            assert np.degrees(2 * np.arccos(dots)).max() > 10.0
        assert np.abs(s_new.ham_state[:, 2]).max() >= 1.0  # the hammers struck


@pytest.mark.parametrize("left,right", list(itertools.product(BCS, BCS)))
@pytest.mark.parametrize("strain_map", ["cayley", "exp"])
def test_same_blow_up_as_the_reference_kernel(left, right, strain_map):
    """Steps beyond the limit: a slow blow-up (or none, the losses can win), a fast one
    from the mesh-scale noise, an immediate one (the loads of the nodes after the
    failing one stay in the scratch alike); then a reset and a stable run."""
    rng = np.random.default_rng(zlib.crc32(f"{left} {right} {strain_map} blow".encode()))
    beam = make_beam(13, left, right, strain_map, True)
    limit = LieGroupScheme.stability_limit_s(beam)
    for factor, amp in ((1.01, 0.1), (1.03, 0.1), (1.6, 1.0)):
        s_new, r_ref = setup_pair(beam, factor * limit, 8, rng, check_stability=False, amp=amp)
        step, node = run_both(s_new, r_ref, (50, 2000, 5000), rng)
        if factor > 1.01:
            assert step >= 0 and 0 <= node <= beam.elements
        for s in (s_new, r_ref.s):
            s.reset()
            s.set_velocity(np.full((beam.nodes, 6), 0.3))
            s.dt_s = 0.5 * limit
        assert run_both(s_new, r_ref, (300,), rng) == (-1, -1)


def test_immediate_blow_up_at_the_first_free_node_and_nan():
    beam = make_beam(9, "clamped", "pinned", "cayley", False)
    dt = 0.5 * LieGroupScheme.stability_limit_s(beam)
    s_new, r_ref = setup_pair(beam, dt, 8, np.random.default_rng(3))
    for s in (s_new, r_ref.s):
        xi = s.xi.copy()
        xi[5, 4] = 1e6  # a runaway velocity in the middle
        xi[7, 1] = np.nan
        s.set_velocity(xi)
    assert run_both(s_new, r_ref, (10,), np.random.default_rng(4))[0] == 0
