"""Exit statuses shared by every command group, and telling a closed standard output."""

from __future__ import annotations

import os
import select
import signal
import sys

EXIT_ERROR = 1
#: Exit status when standard output is closed early (``| head``): a shell's for SIGPIPE.
EXIT_PIPE = 128 + signal.SIGPIPE


def _stdout_closed() -> bool:
    """Whether standard output's reader has gone (``| head``); if so, what is still buffered
    goes to /dev/null, so that Python's flush at exit does not complain either."""
    try:
        sys.stdout.flush()
        # Nothing was left to write: ask the pipe itself (no reader: POLLERR).
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        if not any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poll.poll(0)):
            return False
    except (BrokenPipeError, ValueError):
        pass
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return True
