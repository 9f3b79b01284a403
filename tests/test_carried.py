"""The carried linear voice's pose track (engine/_carried_kernels.py, docs/theory.md §10.5):
advanced frame by frame from the closed form on the check grid, it stays within 1e-12 of
the closed form over a 60 s decay and gives the same bits however the frames are cut."""
from __future__ import annotations

import math

import numpy as np
import pytest

from reissner_audio.engine import _carried_kernels as ck

FS, K, GRID = 48_000, 20, 128
DT = 1.0 / (FS * K)


def _anchor(omega_rad_s, alpha_before, alpha_after, S_anchor, seed=1):
    """A rigid motion turning at ``omega_rad_s`` about a random axis, its drag α (1/s)
    before and after its anchor step."""
    rng = np.random.default_rng(seed)
    a = np.zeros(ck.ANCHOR_LEN)
    n = rng.normal(size=3)
    a[ck.AXIS : ck.AXIS + 3] = n / np.linalg.norm(n)
    Rq, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    a[ck.ROT :] = (Rq * np.sign(np.linalg.det(Rq))).ravel()
    a[ck.S_], a[ck.A_BEFORE], a[ck.A_AFTER] = S_anchor, alpha_before * DT, alpha_after * DT
    a[ck.OMEGA] = omega_rad_s * DT
    a[ck.CENTRE : ck.CENTRE + 3] = rng.normal(size=3) * 0.1
    a[ck.VELOCITY : ck.VELOCITY + 3] = rng.normal(size=3) * 0.2 * DT
    return a


CASES = {  # ω (rad/s), drag before / after the anchor (1/s), seconds: the glockenspiel's turn, a damper's re-anchor,
    # a spin of more than SMALL_TURN a frame (its angle stays below 200 rad: the closed form's own round-off is 1e-14)
    "glockenspiel": (4.5, 0.23, 0.23, 60), "damper": (4.5, 0.23, 3.0, 60), "fast": (3000.0, 20.0, 20.0, 5)}


@pytest.mark.parametrize("case", list(CASES))
def test_the_pose_track_stays_within_1e_12_of_the_closed_form_over_60_s(case):
    omega, a_before, a_after, seconds = CASES[case]
    S0, frame0 = 1000, 5  # the anchor 37 steps on (a frame crosses it); not on the grid
    anchor = _anchor(omega, a_before, a_after, S0 + 37)
    ref_s, ref_decay = float(S0 + 11), np.array([a_before, a_after]) * DT
    n = FS
    track, exact = np.zeros((ck.POSE_LEN, n)), np.zeros((ck.POSE_LEN, n))
    R = np.zeros((3, 3))
    groups = {"rot": slice(ck.P_ROT, ck.P_ROT + 9), "speed": slice(ck.P_W, ck.P_W + 1),
              "centre": slice(ck.P_CENTRE, ck.P_CENTRE + 3), "velocity": slice(ck.P_VEL, ck.P_VEL + 3),
              "field decay": slice(ck.P_EREF, ck.P_EREF + 1), "field sum": slice(ck.P_SREF, ck.P_SREF + 1)}
    scale = dict.fromkeys(groups, 0.0)  # each quantity's largest magnitude so far: the error relative to it
    worst = dict.fromkeys(groups, 0.0)
    for sec in range(seconds):
        S = S0 + sec * n * K
        ck.pose_track(S, K, n, frame0 + sec * n, GRID, anchor, ref_s, ref_decay, track)
        ck.pose_exact(S, K, n, anchor, ref_s, ref_decay, exact)
        for name, rows in groups.items():
            scale[name] = max(scale[name], float(np.abs(exact[rows]).max()))
            worst[name] = max(worst[name], float(np.abs(track[rows] - exact[rows]).max()) / scale[name])
        if sec in (0, seconds - 1):  # the closed form is the rigid motion of pose_at
            for i in (0, 1, 777, n - 1):
                w, *cv = ck.pose_at(float(S + i * K), anchor, R)
                assert np.allclose(exact[ck.P_ROT : ck.P_ROT + 9, i], R.ravel(), rtol=0, atol=1e-15)
                assert math.isclose(exact[ck.P_W, i], w, rel_tol=1e-15)
                assert np.allclose(exact[ck.P_CENTRE : ck.P_CENTRE + 6, i], cv, rtol=1e-15, atol=0)
    assert all(v <= 1e-12 for v in worst.values()), worst
    Rt = track[ck.P_ROT : ck.P_ROT + 9, -1].reshape(3, 3)  # still a rotation after the small turns
    assert np.abs(Rt @ Rt.T - np.eye(3)).max() < 1e-12


def test_the_pose_track_is_the_same_whatever_the_calls():
    anchor = _anchor(4.5, 0.23, 14.0, 5000)
    ref_decay = np.array([0.23, 14.0]) * DT
    n, S0, frame0 = 3000, 300, 70
    whole = np.zeros((ck.POSE_LEN, n))
    ck.pose_track(S0, K, n, frame0, GRID, anchor, 4000.0, ref_decay, whole)
    cut = np.zeros((ck.POSE_LEN, n))
    part = np.zeros((ck.POSE_LEN, 400))
    rng = np.random.default_rng(2)
    i = 0
    while i < n:
        m = min(int(rng.integers(0, 400)), n - i)
        ck.pose_track(S0 + i * K, K, m, frame0 + i, GRID, anchor, 4000.0, ref_decay, part)
        cut[:, i : i + m] = part[:, :m]
        i += m
    assert np.array_equal(whole, cut)
