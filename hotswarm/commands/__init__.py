"""Subcommand modules, discovered by name: each exposes register(subparsers) and sets `handler`.

A package adds a subcommand by adding a module here; helper modules start with an underscore
or are listed in _NOT_COMMANDS. Modules are imported on demand (`load`): a command line that
names one subcommand imports that one alone, so `hotswarm trials` does not pay for pymavlink or
the audit's imports.
"""

import importlib
import pkgutil

_NOT_COMMANDS = {"common", "render"}

# The subcommand a module registers is its name with hyphens (model_check.py: `model-check`).
COMMAND_NAMES = tuple(sorted(
    info.name.replace("_", "-") for info in pkgutil.iter_modules(__path__)
    if not info.name.startswith("_") and info.name not in _NOT_COMMANDS
))


def load(name: str):
    """The module of subcommand `name` (one of COMMAND_NAMES), imported now if it was not yet."""
    return importlib.import_module(f"{__name__}.{name.replace('-', '_')}")
