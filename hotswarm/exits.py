"""Exit codes shared by every subcommand (0 ok, 1 violation, 2 bad input, 3 no verdict), and the bad-input error."""

from infrastructure.errors import InputError

EXIT_OK, EXIT_VIOLATION, EXIT_USAGE = 0, 1, 2
# No verdict: an incomplete search (state, depth, memory or time limit) or an inconclusive liveness check.
EXIT_NO_VERDICT = 3


class UsageError(InputError):
    """Bad input from the user: reported on one line, exit code 2. Commands raise it for bad flags
    and turn the library's typed input errors (`InputError` and a few spec and swarm errors) into
    it; any other exception is a bug and surfaces as one."""
