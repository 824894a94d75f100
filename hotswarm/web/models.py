"""Models named on the command line as "package.module:ATTR", imported as `python -m` would (never from a request)."""

from __future__ import annotations

import importlib
import os
import sys

from infrastructure.errors import InputError


class ModelReferenceError(InputError):
    """A --model reference that names no model; the message says which part is wrong."""


def import_model(reference: str):
    """The model `reference` names: ATTR is a model (initial_states/actions/next_state) or a
    zero-argument callable returning one."""
    module_name, _, attribute = reference.partition(":")
    if not module_name or not attribute:
        raise ModelReferenceError(f"--model {reference!r} is not of the form package.module:ATTR")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ModelReferenceError(f"--model {reference!r}: cannot import {module_name!r}: {error}") from None
    value = getattr(module, attribute, None)
    if value is None:
        raise ModelReferenceError(f"--model {reference!r}: module {module_name!r} has no attribute {attribute!r}")
    if isinstance(value, type) or (not _is_model(value) and callable(value)):  # a class or factory: its zero-argument model
        try:
            value = value()
        except TypeError as error:
            raise ModelReferenceError(f"--model {reference!r}: {attribute}() cannot be called without arguments: {error}") from None
    if not _is_model(value):
        raise ModelReferenceError(f"--model {reference!r} is a {type(value).__name__}, not a model "
                                  "(initial_states, actions and next_state)")
    return value


def _is_model(value) -> bool:
    return all(callable(getattr(value, name, None)) for name in ("initial_states", "actions", "next_state"))
