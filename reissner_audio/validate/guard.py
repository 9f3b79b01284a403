"""``guard``: A NaN injected into ``_scheme.xi`` stops the render with an InstabilityError naming the step, time
and node; stepping again raises; ``reset()`` recovers; a NaN in every array of a ``set_state``
snapshot is refused, raises, or never reaches the output; a Synth render loop that writes at the end
and ``render_to_wav`` of a runaway strike write no file."""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from ..errors import InstabilityError, ReissnerError
from ._context import CheckResult, Context, _Tally, _first_diff, _render, _same, _state_arrays, _strike_spec


def _inject_nan(scheme, node: int) -> tuple[str, int]:
    """Put a NaN into the scheme's velocity state at ``node``; returns (where, the node an
    InstabilityError should name, or −1 if the scheme's layout does not say)."""
    xi = getattr(scheme, "xi", None)
    if isinstance(xi, np.ndarray) and xi.ndim == 2 and xi.shape[0] > node:
        xi[node, :] = np.nan  # every component: a planar scheme's xi has its own layout
        if np.isnan(scheme.state()["xi"][node]).any():
            return f"_scheme.xi[{node}, :]", node
    st = scheme.state()
    if isinstance(st.get("xi"), np.ndarray) and st["xi"].ndim == 2 and st["xi"].shape[0] > node:
        st["xi"][node, 3] = np.nan  # the axial velocity: in every scheme's layout
        scheme._set_state_arrays(st)  # past set_state's finite-values check: this simulates a blow-up
        return f"state['xi'][{node}, 3] (in the state arrays)", node
    key = next((k for k in ("xi", "vm", "Y", "v") if isinstance(st.get(k), np.ndarray) and st[k].size), None)
    if key is None:
        key = next(k for k, v in st.items() if isinstance(v, np.ndarray) and v.dtype.kind == "f" and v.size)
    st[key].reshape(-1)[min(node, st[key].size - 1)] = np.nan
    scheme._set_state_arrays(st)
    return f"state[{key!r}] (in the state arrays)", -1


def check_guard(ctx: Context) -> CheckResult:
    """The runaway/NaN guard: injected NaN, set_state with NaN, stepping again, files (as-is)."""
    import copy as _copy

    scene = ctx.scene
    tally = _Tally()
    n_pre = 32 * ctx.strictness + 32  # frames before the injection
    probe = ctx.new_synth(scene)
    ref = _render(probe, n_pre + 64)
    nodes = scene.beam.nodes
    j = min(3, nodes - 2)
    # 1. NaN in xi mid-render
    s = ctx.new_synth(scene)
    s.process(n_pre, out=np.zeros((n_pre, s.n_channels)))
    k, dt = s.oversample, s.dt_s
    where, want_node = _inject_nan(s._scheme, j)
    out = np.zeros((64, s.n_channels))
    err = None
    try:
        s.process(64, out=out)
    except InstabilityError as exc:
        err = exc
    except Exception as exc:
        tally.case(False, f"NaN in {where}: {type(exc).__name__} instead of InstabilityError")
    named = ""
    if err is None:
        tally.case(False, f"NaN in {where}: no InstabilityError")
    else:
        want_step = n_pre * k
        node_ok = err.node == want_node if want_node >= 0 else 0 <= err.node < nodes
        ok = err.step == want_step and math.isclose(err.time_s, want_step * dt, rel_tol=1e-12) and node_ok
        named = f"step {err.step}, t = {err.time_s:.6g} s, node {err.node}"
        tally.case(ok, f"NaN in {where}: named {named}, expected step {want_step}, node {want_node}")
        tally.case(str(err.step) in str(err) and f"node {err.node}" in str(err), "the message does not name step and node")
    tally.case(bool(np.all(np.isfinite(out))), "non-finite samples left in the output buffer")
    try:
        s.process(1)
        tally.case(False, "stepping again after the InstabilityError did not raise")
    except InstabilityError:
        tally.case(True)
    s.reset()
    y = _render(s, n_pre + 64)
    tally.case(_same(y, ref), f"reset() after a failure: {_first_diff(y, ref)}")
    scheme_name = s.scene.render.scheme_name
    # 2. set_state with a NaN in each array
    s2 = probe
    s2.reset()
    s2.process(n_pre)
    snap = s2.get_state()
    inert = []
    for name, arr in _state_arrays(snap):
        if arr.size == 0:
            continue
        bad = _copy.deepcopy(snap)
        target = bad
        parts = name.split(".")
        for p in parts[:-1]:
            target = target[p]
        a = target[parts[-1]]
        a.reshape(-1)[min(3 * (a.shape[-1] if a.ndim > 1 else 1), a.size - 1)] = np.nan
        try:
            s2.set_state(bad)
        except ReissnerError:
            tally.case(True)
            continue
        try:
            z = s2.process(16).copy()
        except InstabilityError as exc:
            tally.case(exc.step == n_pre * k and 0 <= exc.node < nodes, f"set_state NaN in {name}: named step {exc.step}, node {exc.node}")
            continue
        except Exception as exc:
            tally.case(False, f"set_state NaN in {name}: {type(exc).__name__}: {exc}")
            continue
        nan_out = int(np.count_nonzero(~np.isfinite(z)))
        if tally.case(nan_out == 0, f"set_state NaN in {name}: no error, {nan_out} non-finite output samples"):
            inert.append(name)
        s2.reset()
    # 3. a Synth render loop that writes at the end, NaN injected: no file
    with tempfile.TemporaryDirectory(prefix="reissner-validate-") as tmp:
        d3 = Path(tmp) / "loop"
        d3.mkdir()
        path = d3 / "nan.wav"
        s3 = probe
        s3.reset()
        try:
            blocks = []
            for b in range(4):
                if b == 2:
                    _inject_nan(s3._scheme, j)
                blocks.append(s3.process(32).copy())
            ctx.hooks.write_wav(path, np.concatenate(blocks), int(round(scene.render.sample_rate_hz)), "FLOAT")
            tally.case(False, "render loop with a NaN: no error, a file was written")
        except InstabilityError:
            tally.case(not list(d3.iterdir()), "render loop with a NaN: a file was left")
        except ReissnerError as exc:
            tally.case(not list(d3.iterdir()), f"render loop with a NaN: {exc}; a file was left")
        # 4. render_to_wav of a runaway strike (only a nonlinear scheme can run away)
        from ..schemes import get_scheme

        if get_scheme(scheme_name).nonlinear:
            pos, d, _ = _strike_spec(scene)
            wild = {"kind": "strike", "time_s": 0.0, "position_m": pos, "direction": list(d),
                    "impulse_ns": 1e4 * scene.beam.mass_kg, "duration_s": 1e-4}  # fmt: skip
            ws = ctx.derive({"excitation": [wild], "render.duration_s": 0.002})
            d4 = Path(tmp) / "runaway"
            d4.mkdir()
            path = d4 / "runaway.wav"
            try:
                ctx.hooks.render_to_wav(ws, path)
                tally.case(False, "render_to_wav of a runaway strike: no InstabilityError")
            except InstabilityError as exc:
                tally.case(not list(d4.iterdir()), "render_to_wav of a runaway strike left a file")
                tally.case(0 <= exc.node < nodes and exc.step >= 0 and math.isfinite(exc.time_s), f"runaway: {exc}")
    figure = (f"NaN at {where} after {n_pre} frames → InstabilityError ({named or 'none'}); "
              f"{tally.cases} guard cases, {tally.failures} not caught")  # fmt: skip
    extra = f"NaN inert (never reached the output) in: {', '.join(inert)}" if inert else ""
    return tally.result("guard", figure, f"as-is ({scene.beam.elements} elements)", extra)
