"""Ending a process without tearing down its interpreter (the console script, the workers
of a study's process pool).

Tearing down an interpreter that has loaded smartbeam, scipy, matplotlib and numba takes
about half a second; a command-line user waits for it after the work is done, and a
process pool waits for each of its workers. Where every file is closed by then, the
process flushes its output and ends with :func:`os._exit`.
"""

from __future__ import annotations

import os
import sys

__all__ = ["exit_now"]


def exit_now(code=0):
    """Flush stdout and stderr (a closed pipe is not an error) and end the process with
    ``code``, without interpreter teardown."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing left to lose
            pass
    os._exit(code)
