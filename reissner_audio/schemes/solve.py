"""The front-end that runs any registered scheme (cf. ``scipy.integrate.solve_ivp``)."""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..model.beam import Beam
from ..errors import InstabilityError, ParameterError
from ..model.loads import LoadMap
from .base import RECORD_WIDTH, Solution, get_scheme


@dataclass(frozen=True)
class Load:
    """A spatial-frame force on the beam.

    Parameters
    ----------
    force_n : sequence of 3 floats
        Force vector (N) at unit signal.
    position_m : float
        Where it acts along the beam (m), interpolated between nodes.
    width_m : float
        0 for a point load; else the full width (m) of a Hann-windowed distributed
        load of the same total force.
    signal : callable t_s -> float, optional
        Time profile (dimensionless); constant 1 when omitted.
    moment_nm : sequence of 3 floats
        Spatial moment (N·m) at unit signal.
    """

    force_n: Sequence[float]
    position_m: float
    width_m: float = 0.0
    signal: Callable[[np.ndarray], np.ndarray] | None = None
    moment_nm: Sequence[float] = (0.0, 0.0, 0.0)


def solve(
    beam: Beam,
    duration_s: float,
    method: str = "lgvi",
    dt_s: float | None = None,
    *,
    initial_velocity: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
    loads: Sequence[Load] = (),
    record_nodes: Sequence[int] = (),
    diagnostics_every: int = 0,
    raise_on_instability: bool = True,
    chunk_steps: int = 8192,
    **options,
) -> Solution:
    """Simulate ``beam`` for ``duration_s`` seconds with one scheme.

    Parameters
    ----------
    beam : Beam
    duration_s : float
        Simulated time (s).
    method : str
        A registered scheme name (``reissner_audio.SCHEMES``).
    dt_s : float, optional
        Step (s); default: the scheme's ``default_step_s`` (for ``"lgvi"`` 0.8 × its
        stability limit, ``ω_max Δt = 1.6`` when lossless).
    initial_velocity : ndarray (N+1, 6) or callable s_m -> (N+1, 6), optional
        Body velocity of every node (rad/s, m/s); the callable gets node positions
        along the beam (m).
    loads : sequence of Load
    record_nodes : sequence of int
        Nodes whose state is kept after every step.
    diagnostics_every : int
        Record energy and momentum every this many steps (0: start and end only).
    raise_on_instability : bool
        Raise :class:`InstabilityError` (default) or return with ``status = -1``.
    **options
        Passed to the scheme class (e.g. ``n_iter`` for ``"lgvi"``).

    Returns
    -------
    Solution
    """
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float)) or not math.isfinite(duration_s) or duration_s < 0:
        raise ParameterError("duration_s", duration_s, "a finite number >= 0 (s)")
    cls = get_scheme(method)
    if dt_s is None:
        dt_s = cls.default_step_s(beam)
    scheme = cls(beam, dt_s, **options)
    n_steps = int(round(duration_s / scheme.dt_s))
    s_m = np.arange(beam.nodes) * beam.spacing_m
    if initial_velocity is not None:
        v = initial_velocity(s_m) if callable(initial_velocity) else initial_velocity
        scheme.set_velocity(np.asarray(v, dtype=np.float64))
    load_map = LoadMap.empty()
    for i, ld in enumerate(loads):
        load_map.add(beam, ld.position_m, ld.force_n, i, ld.width_m, f"loads[{i}].position_m", ld.moment_nm)
    scheme.set_loads(load_map)
    scheme.set_recording(record_nodes)
    records = np.zeros((n_steps, len(record_nodes), RECORD_WIDTH))
    every = diagnostics_every if diagnostics_every > 0 else max(n_steps, 1)
    diag_t, diag_e, diag_m = [], [], []

    def snapshot() -> None:
        d = scheme.diagnostics()
        diag_t.append(scheme.time_s)
        diag_e.append(d.energy_j)
        diag_m.append(np.concatenate([d.angular_momentum, d.linear_momentum]))

    snapshot()
    status, message = 0, "The simulation reached the end of the time span."
    done = 0
    try:
        while done < n_steps:
            k = min(chunk_steps, every - done % every, n_steps - done)
            t = (done + np.arange(k)) * scheme.dt_s
            signals = np.ones((max(len(loads), 1), k))
            for i, ld in enumerate(loads):
                if ld.signal is not None:
                    signals[i] = ld.signal(t)
            scheme.advance(k, signals, records[done : done + k])
            done += k
            if done % every == 0 or done == n_steps:
                snapshot()
    except InstabilityError as exc:
        if raise_on_instability:
            raise
        status, message = -1, str(exc)
        records = records[: exc.step]
    n = len(records)
    return Solution(
        t_s=(np.arange(n) + 1) * scheme.dt_s,
        records=records,
        diag_t_s=np.array(diag_t),
        energy_j=np.array(diag_e),
        momentum=np.array(diag_m).reshape(-1, 6),
        status=status,
        message=message,
        scheme=scheme,
    )
