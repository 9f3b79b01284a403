"""A process that exits while a ``prepare()``'s 3D warm-up thread still compiles waits for
it: with a cold numba cache the thread, killed at interpreter shutdown in the middle of a
compilation, printed a fatal-error dump (issue 10)."""
import os
import subprocess
import sys
from pathlib import Path

#: Run in a fresh interpreter: the warm-up made slow (a second's sleep before it, a marker
#: written after it), and the process exits right after prepare().
_CHILD = """
import sys, time
import reissner_audio as ra
from reissner_audio.engine import synth as m
real = m._warm_up
def slow(*args):
    time.sleep(1.0)
    real(*args)
    open(sys.argv[1], "w").write("compiled")
m._warm_up = slow
s = ra.Synth.from_preset("steel-bar", {"beam.elements": 8})
s.prepare(48000, 64)
assert s._warm_up is not None and s._warm_up.is_alive()
"""


def test_a_process_exiting_during_the_3d_warm_up_waits_for_it(tmp_path):
    marker = tmp_path / "warm"
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    p = subprocess.run([sys.executable, "-c", _CHILD, str(marker)], capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "Fatal Python error" not in p.stderr, p.stderr[-2000:]
    assert marker.read_text() == "compiled"  # the thread ran to its end before the interpreter went
