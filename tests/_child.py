"""Run Python code in a fresh process on this tree's package (a test's own process has
imported and compiled whatever other tests asked for): the one subprocess runner of the
start-up, compilation and allocation tests."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import reissner_audio as ra

#: The tree whose ``reissner_audio`` the tests import (whatever PYTHONPATH or install found it).
TREE = str(Path(ra.__file__).resolve().parents[1])


def run_child(code: str, *args: str, timeout_s: float = 600, **env: str) -> str:
    """The stdout of ``python -c code args…`` with this tree first on PYTHONPATH and
    ``env`` added to the environment; the child must exit 0 (else the test fails with
    the end of its stderr)."""
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=timeout_s,
                         env={**os.environ, "PYTHONPATH": TREE, **env})  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def child_literal(code: str, *args: str, **env: str):
    """The Python literal that the child printed on its last line (:func:`run_child`)."""
    return ast.literal_eval(run_child(code, *args, **env).strip().splitlines()[-1])
