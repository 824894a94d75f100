"""Exit codes shared by every subcommand, and the error that means "bad input" (exit 2)."""

from infrastructure.errors import InputError

EXIT_OK, EXIT_VIOLATION, EXIT_USAGE = 0, 1, 2


class UsageError(InputError):
    """Bad input from the user: reported on one line, exit code 2. Commands raise it for bad flags
    and turn the library's typed input errors (`InputError` and a few spec and swarm errors) into
    it; any other exception is a bug and surfaces as one."""
