"""Is the K = 1 blow-up of ``whirling-rod`` the filter's rest-state directions? (docs/theory.md
§15.8). The rod as shipped runs at K = 2 through its strikes (to 15.4 ms), is handed to
K = 1 (``schemes.substeps.change_step``), and runs on with its filter **rebuilt at the
current configuration** every ``M`` steps (``Y = Δt² S B(q) M⁻¹ B(q)ᵀ S`` with the strain
Jacobian of the current strains instead of the rest state's, factored as
``filtered.factor_filter`` does; dense and slow — an experiment, not a scheme). Printed:
the largest twist and bending curvature and the energy every millisecond, or where it
blows up; M = 0 is the shipped rest-state filter.

Run from the repository root (about a minute at the defaults)::

    PYTHONPATH=. python3 benchmarks/filtered_bent_filter.py [--every 0,1,2,8] [--duration 0.02]
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse  # noqa: E402
from _common import RESULTS, write_result  # noqa: E402
from filtered_floor import whirl_at  # noqa: E402

import reissner_audio as ra  # noqa: E402
from reissner_audio.model._discrete import compute_strains  # noqa: E402
from reissner_audio.model.lie import dcayinvT_pair_s  # noqa: E402
from reissner_audio.model.linear import linear_model  # noqa: E402
from reissner_audio.schemes.filtered import FILTER_C, FilteredLieGroupScheme, factor_filter  # noqa: E402
from reissner_audio.schemes.substeps import change_step  # noqa: E402

FS = 48000.0
SWITCH_S = 0.0154


class BentFilter:
    """Rebuilds a scheme's filter from its current strains (the rest state's recipe)."""

    def __init__(self, beam):
        self.beam = beam
        self.free = linear_model(beam).free_dofs
        M = np.zeros((6 * beam.nodes, 6 * beam.nodes))
        for j, Mj in enumerate(beam.node_mass_matrices()):
            M[6 * j : 6 * j + 6, 6 * j : 6 * j + 6] = Mj
        self.m_inv = scipy.sparse.csr_matrix(np.linalg.inv(M[np.ix_(self.free, self.free)]))  # block diagonal
        self.s = np.tile(np.sqrt(beam.stiffness / beam.spacing_m), beam.elements)

    def __call__(self, scheme):
        b = self.beam
        x = np.zeros((b.elements, 6))
        compute_strains(scheme.q, scheme.r, b.strain_map_code, x)
        B = np.zeros((6 * b.elements, 6 * b.nodes))
        eye = np.eye(6)
        for k in range(b.elements):
            for i in range(6):
                f, g = dcayinvT_pair_s(*x[k], *eye[i])
                B[6 * k + i, 6 * k : 6 * k + 6] = -np.asarray(f)
                B[6 * k + i, 6 * k + 6 : 6 * k + 12] = np.asarray(g)
        Bf = scipy.sparse.csr_matrix(B[:, self.free] * self.s[:, None])
        Y = (scheme.dt_s**2 * (Bf @ self.m_inv @ Bf.T)).tocsr()
        Y = 0.5 * (Y + Y.T)
        A = (scipy.sparse.identity(len(self.s)) + Y / 12.0 + FILTER_C * (Y @ Y)).toarray()
        A[np.abs(A) < 1e-12 * np.abs(A).max()] = 0.0
        scheme._A, scheme._s = 0.5 * (A + A.T), self.s
        scheme._filter = factor_filter(scheme._A, self.s)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", default="0,1,2,8", help="refresh periods M (steps, dividing 48), comma-separated; 0: never")
    ap.add_argument("--duration", type=float, default=0.02, help="K = 1 span after the switch (s)")
    args = ap.parse_args()
    scene = ra.load_preset("whirling-rod")
    beam = scene.beam
    hi = whirl_at(scene, SWITCH_S, check_stability=True)
    n = int(round(SWITCH_S * 2 * FS))
    bent = BentFilter(beam)
    e = np.zeros((beam.elements, 6))
    results = {}
    for every in (int(x) for x in args.every.split(",")):
        lo = FilteredLieGroupScheme(beam, 1.0 / FS)
        if every:
            bent(lo)
        change_step(hi, lo)
        rows, blew = [], None
        chunk = every or 48  # (every divides 48: a reading every millisecond)
        try:
            while lo.step_count < n // 2 + int(round(args.duration * FS)):
                lo.advance(chunk)
                if every:
                    bent(lo)
                if lo.step_count % 48 == 0:
                    compute_strains(lo.q, lo.r, beam.strain_map_code, e)
                    x = e / beam.spacing_m - beam.stress_free_strain
                    rows.append((lo.step_count / FS - SWITCH_S, float(np.abs(x[:, 0]).max()),
                                 float(np.abs(x[:, 1:3]).max()), lo.diagnostics().energy_j))  # fmt: skip
        except ra.InstabilityError as exc:
            blew = exc.time_s - SWITCH_S
        label = f"refresh every {every} steps" if every else "rest-state filter"
        last = rows[-1] if rows else (0.0, float("nan"), float("nan"), float("nan"))
        print(f"{label:26s} " + (f"BLEW UP {1e3 * blew:.2f} ms after the switch" if blew is not None else
              f"bounded for {1e3 * args.duration:g} ms") + f"; last reading +{1e3 * last[0]:.1f} ms: twist {last[1]:.3g}"
              f" 1/m, curvature {last[2]:.3g} 1/m, energy {last[3]:.4g} J", flush=True)  # fmt: skip
        results[label] = {"blew_up_after_s": blew, "readings": rows}
    write_result({"switch_s": SWITCH_S, "duration_s": args.duration, "cases": results},
                 RESULTS / "filtered_bent_filter.json", "filtered_bent_filter.py", None)  # fmt: skip


if __name__ == "__main__":
    main()
