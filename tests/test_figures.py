"""The study figures: labels that do not overlap, legends outside the data, visible
hatching for refused cells (synthetic results, no render)."""
from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from reissner_audio.studies import plots
from reissner_audio.studies.stability import StabilityCell, StabilityMap
from reissner_audio.studies.work_precision import Reference, WorkPrecisionResult, WorkPrecisionRow


def test_labels_of_coincident_points_do_not_overlap():
    fig, ax = plt.subplots(constrained_layout=True)
    pts = [(1.0, 1.0, f"{n}/{k}") for n in (8, 16) for k in (2, 4, 8)] + [(1.05, 1.02, "64/58"), (3.0, 2.0, "32/15")]
    ax.plot([p[0] for p in pts], [p[1] for p in pts], "o")
    ax.set_xlim(0, 4)
    ax.set_ylim(0, 3)
    boxes = plots.place_labels(ax, pts)
    plt.close(fig)
    assert len(boxes) == len(pts)
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), (a, b)


def _row(scheme, n, k, cpu, cents, db, f=1.0):
    return WorkPrecisionRow(scheme, n, f, k, 1e-6, 1.0, cpu, cents, cents / 2, db)


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions would save (kept open for inspection)."""
    kept = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: kept.append(fig) or path)
    yield kept
    for fig in kept:
        plt.close(fig)


def _outside_every_axes(fig) -> bool:
    renderer = fig.canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(renderer)
    return not any(legend.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes)


def test_work_precision_labels_apart_and_legend_outside(figures):
    ref = Reference("lgvi", 64, 8, 32, 16, (50.0, 140.0), 0.005, 0.003, -53.0, 2.0)
    rows = tuple(_row(s, n, k, 0.1 * n / 8, 600 / n**2, -n / 2.0)  # two schemes on top of each other
                 for s in ("lgvi", "intrinsic") for n, k in ((8, 2), (16, 4), (32, 8)))  # fmt: skip
    plots.plot_work_precision(WorkPrecisionResult("synthetic", 5000.0, 0.1, 48000.0, 1e-3, 0.1, 0, ref, rows), "x.png")
    (fig,) = figures
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes[:2]:  # the labelled panels (the third shows conservation errors, unlabelled)
        boxes = [t.get_window_extent(renderer) for t in ax.texts]
        assert len(boxes) == len(rows)
        assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    assert _outside_every_axes(fig)
    assert "N = 8, 16, 32" in fig.get_suptitle()


def test_stability_map_hatches_refused_cells_and_keeps_the_legend_outside(figures):
    grid = (1.0, 1.98, 2.02, 8.0)
    cells = tuple(tuple(StabilityCell(x, a, "failed" if x > 2 else "stable", math.inf if x > 2 else 0.1,
                                      "refused: too long" if x > 2 else "", 1e-6, 48000.0, 1,
                                      "unstable: blew up" if x > 2 else "")  # fmt: skip
                        for x in grid) for a in (1e-3, 0.3))
    m = StabilityMap("synthetic", "lgvi", 8, 1e5, 1.995, grid, (1e-3, 0.3), 10.0, 2000.0, 0.1, "lgvi", 1.0,
                     ((50.0,), (60.0,)), cells)  # fmt: skip
    plots.plot_stability_map([m], "x.png")
    (fig,) = figures
    fig.canvas.draw()
    ax = fig.axes[0]
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert len(hatched) == 4  # the refused cells, drawn over their colour in a dark line colour
    assert all(max(p.get_edgecolor()[:3]) < 0.5 and p.get_edgecolor()[3] > 0 for p in hatched)
    assert sorted(t.get_text() for t in ax.texts) == ["0.1"] * 4 + ["B"] * 4
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])  # equal-width columns
    assert _outside_every_axes(fig)


def test_the_figures_are_written(tmp_path):
    ref = Reference("lgvi", 64, 8, 32, 16, (50.0,), 0.005, 0.003, -53.0, 2.0)
    wp = WorkPrecisionResult("synthetic", 5000.0, 0.1, 48000.0, 1e-3, 0.1, 0, ref, (_row("modal", 8, 2, 0.1, 6.0, -3.0),))
    assert plots.plot_work_precision(wp, tmp_path / "wp.png").stat().st_size > 10_000
