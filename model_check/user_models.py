"""A user's model by reference (`package.module:ATTR`), checked for the interface and for a sound `canonical` before a search.

`load_model` resolves the reference to a model (ATTR is a model, or a zero-argument callable,
such as a class with defaults, returning one); `check_canonical` tests a declared symmetry on a
sample of reachable states. Both raise `ModelError` (an InputError: one line, exit 2) for bad
input, since a wrong `canonical` otherwise gives a wrong state count without a word.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import sys
from collections import deque
from collections.abc import Callable, Hashable
from pathlib import Path

from infrastructure.errors import InputError

REQUIRED = ("initial_states", "actions", "next_state", "properties")
SAMPLE_STATES = 300  # states reached (breadth-first, unreduced) on which `canonical` is checked


class ModelError(InputError):
    """A model reference that does not resolve to a model, or a model whose declarations fail their check."""


def short(value: object, limit: int = 160) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _module(name: str):
    if name.endswith(".py"):  # a file path: load it under its stem
        path = Path(name)
        if not path.is_file():
            raise ModelError(f"no model file {name}")
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[path.stem] = module
        spec.loader.exec_module(module)
        return module
    if os.getcwd() not in sys.path and "" not in sys.path:  # as `python -m` does: modules beside you import
        sys.path.insert(0, os.getcwd())
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as error:
        if error.name and (name == error.name or name.startswith(error.name + ".")):
            raise ModelError(f"no module named {error.name!r} (from {name!r}; run from the folder it is importable from)") from None
        raise ModelError(f"cannot import {name}: {error}") from None


def is_model(candidate: object) -> bool:
    return not inspect.isclass(candidate) and all(callable(getattr(candidate, name, None)) for name in REQUIRED)


def load_model(reference: str):
    """The model `reference` names: `package.module:ATTR` or `path/to/file.py:ATTR`."""
    model = _resolve(reference)
    for prop in model.properties():
        if not all(hasattr(prop, name) for name in ("name", "expectation", "condition", "over")):
            raise ModelError(f"{reference}: properties() must return model_check.engine.Property objects, "
                             f"got a {type(prop).__name__}")
    return model


def _resolve(reference: str):
    module_name, colon, attribute = reference.rpartition(":")
    if not colon or not module_name or not attribute:
        raise ModelError(f"a model reference is package.module:ATTR, got {reference!r}")
    try:
        module = _module(module_name)
    except ModelError:
        raise
    except Exception as error:  # the user's module failed while importing: their input, reported as such
        raise ModelError(f"importing {module_name} failed: {type(error).__name__}: {error}") from None
    try:
        found = getattr(module, attribute)
    except AttributeError:
        raise ModelError(f"module {module_name} has no attribute {attribute!r}") from None
    if is_model(found):
        return found
    if not callable(found):
        raise ModelError(f"{reference} is a {type(found).__name__}, not a model (a model has "
                         f"{', '.join(n + '()' for n in REQUIRED)}) nor a zero-argument callable returning one")
    try:
        inspect.signature(found).bind()
    except TypeError:
        raise ModelError(f"{reference} is neither a model nor callable without arguments") from None
    except ValueError:  # a builtin without a signature: try the call
        pass
    model = found()
    if not is_model(model):
        missing = [name for name in REQUIRED if not callable(getattr(model, name, None))]
        raise ModelError(f"{reference}() returned a {type(model).__name__}, not a model: it lacks {', '.join(missing)}")
    return model


def check_canonical(model, canonical: Callable[[Hashable], Hashable], sample: int = SAMPLE_STATES) -> int:
    """Check `canonical` on up to `sample` states reached breadth-first without it: it is
    idempotent, keeps each state property's verdict, and commutes with the successor relation up
    to canonical form (the canonical successors of a state and of its representative are the
    same set). Returns the number of states checked; raises ModelError at the first failure."""
    properties = [p for p in model.properties() if p.over == "state"]
    seen: set = set()
    frontier: deque = deque()
    for state in model.initial_states():
        if state not in seen:
            seen.add(state)
            frontier.append((state, 0))
    checked = 0

    def successors(state) -> set:
        found = set()
        for action in model.actions(state):
            after = model.next_state(state, action)
            if after is not None:
                found.add(canonical(after))
        return found

    while frontier and checked < sample:
        state, depth = frontier.popleft()
        checked += 1
        where = f"on a state reached in {depth} steps, {short(state)}"
        representative = canonical(state)
        try:
            hash(representative)
        except TypeError:
            raise ModelError(f"canonical returns an unhashable {type(representative).__name__} {where}") from None
        if canonical(representative) != representative:
            raise ModelError(f"canonical is not idempotent: canonical(canonical(s)) != canonical(s) {where}")
        for prop in properties:
            if bool(prop.condition(state)) != bool(prop.condition(representative)):
                raise ModelError(f"canonical changes the verdict of {prop.name} {where}: it is not a symmetry of the model")
        if successors(state) != successors(representative):
            raise ModelError(f"canonical does not commute with the successors {where}: its representative "
                             f"{short(representative)} has other canonical successors")
        for action in model.actions(state):
            after = model.next_state(state, action)
            if after is not None and after not in seen:
                seen.add(after)
                frontier.append((after, depth + 1))
    return checked
