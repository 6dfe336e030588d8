"""The `bumpyline` command run in this process, as ``cli.main(argv)`` with its output captured,
for the tests of what a command prints and writes: it returns what a subprocess would
(`subprocess.CompletedProcess`: returncode, stdout, stderr) without starting Python, numpy,
numba and the compiled kernel again for every call (about a second of CPU each).

A test of what only a process shows, its exit status as the shell sees it, a signal or a kill,
starts a real one (`shell`).
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys

from bumpyline import cli


def bumpyline(*args, timeout=None) -> subprocess.CompletedProcess:
    """``bumpyline args`` in this process; `timeout` is accepted for the subprocess form's
    sake and not enforced."""
    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:  # argparse: --help, a usage error
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess(["bumpyline", *argv], rc, out.getvalue(), err.getvalue())


def shell(*args, timeout=300, **kw) -> subprocess.CompletedProcess:
    """``python -m bumpyline.cli args`` as a subprocess, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "bumpyline.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, **kw)
