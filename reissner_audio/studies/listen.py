"""Look and listen in one place: the HTML page ``compare`` writes beside its WAVs and
figures (``index.html``), so that the comparison is heard, not only plotted.

The page has one row per amplitude — the nonlinear and the linear render in
``<audio controls>`` players and the measured differences — and then the figures.
Every link is relative (the file names in the same folder), so the folder can be moved,
zipped or served as it is. No JavaScript, no external resource.
"""
from __future__ import annotations

import html
import math

__all__ = ["PAGE_NAME", "compare_page"]

#: The page's file name in the output folder.
PAGE_NAME = "index.html"

_FIGURE_CAPTIONS = {
    "spectrograms": "Spectrograms at the largest amplitude: linearised | geometrically exact",
    "glide": "Pitch of the fundamental against time, each amplitude",
    "extra_partials": "Partials the linear render lacks, and the difference between the renders",
    "backbone": "Backbone: early frequency of the fundamental against its amplitude",
    "energy": "Energy of the beam against time, both models",
}

_STYLE = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #ccc;padding:.3em .6em;text-align:right}
th{background:#f4f4f4}td.player{text-align:left}audio{width:260px}figure{margin:1.5em 0}
img{max-width:100%;border:1px solid #eee}figcaption{color:#555;font-size:.9em}"""


def _num(value: float, fmt: str, unit: str = "") -> str:
    if not math.isfinite(value):
        return "none" if value < 0 else "—"
    return f"{value:{fmt}}{unit}"


def _audio(name: str) -> str:
    src = html.escape(name, quote=True)
    return f'<audio controls preload="none" src="{src}"></audio><br><a href="{src}">{html.escape(name)}</a>'


def compare_page(result) -> str:
    """The page of a :class:`~reissner_audio.studies.compare.CompareResult`, as HTML text.

    Parameters
    ----------
    result : CompareResult
        Its WAVs, figures and summary are referenced by file name (relative links).

    Returns
    -------
    str
    """
    r0 = result
    e = html.escape
    head = (f"{e(r0.preset)}: {e(r0.scheme_nonlinear)} against {e(r0.scheme_linear)}, both at "
            f"{r0.oversample}× ({r0.dt_s * 1e6:.3g} µs), {r0.duration_s:g} s at {r0.sample_rate_hz:g} Hz; "
            f"fundamental {r0.fundamental_model_hz:.2f} Hz (linear model); pickup {r0.channel} ({e(r0.unit)})")  # fmt: skip
    rows = []
    for r in result.rows:
        extra = "none" if not math.isfinite(r.extra_level_db) else f"{r.extra_level_db:.1f} dB ({len(r.extra_partials_hz)})"
        rows.append(
            "<tr>"
            f"<td>{r.amplitude:g}</td>"
            f'<td class="player">{_audio(r.wav_nonlinear.name)}</td>'
            f'<td class="player">{_audio(r.wav_linear.name)}</td>'
            f"<td>{_num(r.shift_cents, '+.2f')}</td>"
            f"<td>{_num(r.glide_start_cents, '+.1f')} → {_num(r.glide_end_cents, '+.1f')}</td>"
            f"<td>{_num(r.difference_db, '.1f')}</td>"
            f"<td>{extra}</td>"
            f"<td>{r.gain:.4g}</td>"
            "</tr>"
        )
    figures = []
    for key, path in result.figures.items():
        caption = _FIGURE_CAPTIONS.get(key, key)
        src = html.escape(path.name, quote=True)
        figures.append(f'<figure><a href="{src}"><img src="{src}" alt="{e(caption)}"></a>'
                       f"<figcaption>{e(caption)}</figcaption></figure>")  # fmt: skip
    summary = html.escape(result.summary.name, quote=True)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{e(r0.preset)}: nonlinear against linear</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>{e(r0.preset)}: nonlinear against linear</h1>
<p>{head}</p>
<p>Each pair shares one gain (the louder render at −1 dBFS), so a difference in loudness
stays audible. Amplitude A multiplies every excitation's strength.</p>
<table>
<thead><tr><th>A</th><th>nonlinear</th><th>linear</th><th>shift (cents)</th><th>glide (cents)</th>
<th>difference (dB)</th><th>extra partials</th><th>gain</th></tr></thead>
<tbody>
{chr(10).join(rows)}
</tbody>
</table>
<p>The numbers: <a href="{summary}">{e(result.summary.name)}</a>.</p>
{chr(10).join(figures)}
</body>
</html>
"""
