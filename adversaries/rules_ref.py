"""Rules named the way users write them, "package.module:ATTRIBUTE", imported as `python -m` would.

A reference is resolved by importing in the process that needs the value, with the working
directory on sys.path, so that a scenario or schedule carrying only the reference string rebuilds
its rules in a process pool or Dask worker, or in a later `hotswarm replay`, without a registry
filled in by whoever started the run. ATTRIBUTE is a `Rules` value or a zero-argument callable
returning one; it is resolved once per process.
"""

from __future__ import annotations

import importlib
import os
import sys

from hotstuff_spec import Rules
from infrastructure.errors import InputError

REFERENCE_FORM = "package.module:ATTRIBUTE"


class RulesReferenceError(InputError, ValueError):
    """A rules reference that names no Rules value; the one-line message says which part is wrong.
    A ValueError too, so that a scenario built from it reports an invalid scenario."""


def is_reference(name: str) -> bool:
    return ":" in name


_RESOLVED: dict[str, Rules] = {}  # per process: a callable's value is made once, so it stays one value


def import_rules(reference: str) -> Rules:
    """The Rules value `reference` ("package.module:ATTRIBUTE") names; RulesReferenceError otherwise."""
    resolved = _RESOLVED.get(reference)
    if resolved is not None:
        return resolved
    module_name, _, attribute = reference.partition(":")
    if not module_name or module_name.startswith(".") or not attribute or ":" in attribute:
        raise RulesReferenceError(f"rules reference {reference!r} is not of the form {REFERENCE_FORM}")
    module = _import_from_working_directory(reference, module_name)
    try:
        value = getattr(module, attribute)
    except AttributeError:
        raise RulesReferenceError(f"rules {reference!r}: module {module_name!r} has no attribute {attribute!r}") from None
    if callable(value) and not isinstance(value, Rules):
        try:
            value = value()
        except TypeError as error:
            raise RulesReferenceError(f"rules {reference!r}: {attribute}() cannot be called without arguments: {error}") from None
    if not isinstance(value, Rules):
        raise RulesReferenceError(f"rules {reference!r} is of type {type(value).__name__}, not a hotstuff_spec.Rules value "
                                  "(nor a zero-argument callable returning one)")
    _RESOLVED[reference] = value
    return value


def _import_from_working_directory(reference: str, module_name: str):
    working_directory = os.getcwd()
    if working_directory not in sys.path and "" not in sys.path:
        sys.path.insert(0, working_directory)  # first, as `python -m` puts it
    importlib.invalidate_caches()  # the module may have been written after this process last looked
    try:
        return importlib.import_module(module_name)
    except ImportError as error:
        raise RulesReferenceError(f"rules {reference!r}: cannot import module {module_name!r} "
                                  f"(from {working_directory}): {error}") from None
