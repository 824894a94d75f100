"""Pausing the cyclic garbage collector around long runs that allocate only acyclic values."""

from __future__ import annotations

import functools
import gc


def cyclic_gc_paused(function):
    """Searches and Twins runs allocate millions of acyclic tuples and frozen dataclasses, and
    keep large memo tables alive; the cyclic collector would rescan them again and again (a
    quarter of a model-checking run, a sixth of a Twins run) and can free almost none, so it
    waits until the call returns. Nested calls leave it paused until the outermost returns."""

    @functools.wraps(function)
    def paused(*args, **kwargs):
        collecting = gc.isenabled()
        gc.disable()
        try:
            return function(*args, **kwargs)
        finally:
            if collecting:
                gc.enable()

    return paused
