"""The cyclic collector is paused inside a decorated call and restored after, also on errors."""

import gc

import pytest

from infrastructure.gc_pause import cyclic_gc_paused


@cyclic_gc_paused
def _inner():
    return gc.isenabled()


@cyclic_gc_paused
def _outer(fail: bool):
    seen = (gc.isenabled(), _inner(), gc.isenabled())
    if fail:
        raise RuntimeError("boom")
    return seen


def test_paused_inside_restored_after_also_when_nested_or_failing():
    assert gc.isenabled()
    assert _outer(False) == (False, False, False)  # the inner call does not re-enable it early
    assert gc.isenabled()
    with pytest.raises(RuntimeError):
        _outer(True)
    assert gc.isenabled()
    gc.disable()
    try:
        _inner()
        assert not gc.isenabled()  # left as the caller had it
    finally:
        gc.enable()
