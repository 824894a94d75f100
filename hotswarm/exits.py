"""Exit codes shared by every subcommand (0 ok, 1 violation, 2 bad input, 3 no verdict, 130/143 stopped), and the bad-input error."""

import signal

from infrastructure.errors import InputError

EXIT_OK, EXIT_VIOLATION, EXIT_USAGE = 0, 1, 2
# No verdict: an incomplete search (state, depth, memory or time limit) or an inconclusive liveness check.
EXIT_NO_VERDICT = 3
# Stopped from outside, after printing what was done so far: the shell's 128 + signal number
# (infrastructure.stopping.Stopped.exit_code computes the same).
EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM


class UsageError(InputError):
    """Bad input from the user: reported on one line, exit code 2. Commands raise it for bad flags
    and turn the library's typed input errors (`InputError` and a few spec and swarm errors) into
    it; any other exception is a bug and surfaces as one."""
