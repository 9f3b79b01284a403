"""The ``reissner-audio`` command line (argparse, exit codes, one-line errors): :mod:`.main`."""
