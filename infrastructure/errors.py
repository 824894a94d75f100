"""The typed error family for bad input (a flag, a scenario, a schedule file): what a command reports as exit 2."""

from __future__ import annotations


class InputError(ValueError):
    """Input from a user or a file that cannot be used; the message names what is wrong, on one line.

    Library code raises a subclass (or this class) only for input it was handed, never for its own
    mistakes, so a command line can report exactly these as "bad input" and let anything else
    surface as the bug it is."""
