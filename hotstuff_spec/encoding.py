"""Canonical, process-stable byte encoding of spec values, and the content digest built on it."""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import inspect
import struct
import types

# Tags keep the encoding injective across types: (1,) and "1" and 1 never collide.
_NONE, _FALSE, _TRUE, _INT, _STR, _BYTES, _TUPLE, _FSET, _FLOAT, _DATACLASS, _ENUM = (
    b"N", b"F", b"T", b"I", b"S", b"B", b"(", b"{", b"D", b"C", b"E"
)


class UnencodableError(TypeError):
    """A value has no canonical encoding, so no id that is stable across processes."""


_pack_length = struct.Struct(">I").pack

# How instances of a dataclass type encode, once the general path has found out (a memo only):
# None for content-digest types (blocks), else (header, field names). Only types whose instances
# have no __dict__ and no custom attribute lookup are remembered, so an instance's attributes are
# its class's (and its fields'), and content_digest, if any, a plain method: the general path
# would decide the same for every instance.
_DATACLASS_PLANS: dict[type, tuple[bytes, tuple[str, ...]] | None] = {}
_PLAN_LIMIT = 1 << 10


def _length(n: int) -> bytes:
    return _pack_length(n)


def encode_canonical(value: object) -> bytes:
    """Encode `value` to bytes that are equal exactly when the values are equal.

    Python's `hash` of str and bytes is salted per process, so ids must come from this encoding
    instead. Supported: None, bool, int, str, bytes, float, tuple, frozenset (order-free), Enum,
    and frozen dataclasses of those (by field name). Anything else raises UnencodableError.
    """
    out: list[bytes] = []
    _encode(value, out)
    return b"".join(out)


def _encode(value: object, out: list[bytes]) -> None:
    # Values of exactly these types (what block contents are made of), and of dataclass types
    # already planned, take a direct path first; the general path below (whose order of tests
    # defines the encoding, e.g. bool and IntEnum before int) produces the same bytes for them.
    kind = type(value)
    if kind is int:
        raw = str(value).encode()
        out.append(_INT + _pack_length(len(raw)) + raw)
    elif kind is str:
        raw = value.encode("utf-8", "surrogatepass")
        out.append(_STR + _pack_length(len(raw)) + raw)
    elif kind is tuple:
        out.append(_TUPLE + _pack_length(len(value)))
        for item in value:
            _encode(item, out)
    elif kind in _DATACLASS_PLANS:
        plan = _DATACLASS_PLANS[kind]
        if plan is None:
            raw = value.content_digest().encode()
            out.append(_BYTES + _pack_length(len(raw)) + raw)
        else:
            header, names = plan
            out.append(header)
            for name in names:
                _encode(name, out)
                _encode(getattr(value, name), out)
    elif value is None:
        out.append(_NONE)
    elif value is True:
        out.append(_TRUE)
    elif value is False:
        out.append(_FALSE)
    elif isinstance(value, enum.Enum):
        name = type(value).__qualname__ + "." + value.name
        raw = name.encode()
        out.append(_ENUM + _length(len(raw)) + raw)
    elif isinstance(value, int):
        raw = str(value).encode()
        out.append(_INT + _length(len(raw)) + raw)
    elif isinstance(value, str):
        raw = value.encode("utf-8", "surrogatepass")
        out.append(_STR + _length(len(raw)) + raw)
    elif isinstance(value, bytes):
        out.append(_BYTES + _length(len(value)) + value)
    elif isinstance(value, float):
        out.append(_FLOAT + struct.pack(">d", value))
    elif isinstance(value, tuple):
        out.append(_TUPLE + _length(len(value)))
        for item in value:
            _encode(item, out)
    elif isinstance(value, frozenset):
        items = sorted(encode_canonical(item) for item in value)
        out.append(_FSET + _length(len(items)))
        out.extend(_length(len(item)) + item for item in items)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        digest_of = getattr(value, "content_digest", None)
        if callable(digest_of):  # spec objects (blocks) encode by their id, not their subtree
            _remember_plan(value, None)
            raw = digest_of().encode()
            out.append(_BYTES + _length(len(raw)) + raw)
            return
        name = type(value).__qualname__.encode()
        fields = dataclasses.fields(value)
        header = _DATACLASS + _length(len(name)) + name + _length(len(fields))
        _remember_plan(value, (header, tuple(field.name for field in fields)))
        out.append(header)
        for field in fields:
            _encode(field.name, out)
            _encode(getattr(value, field.name), out)
    else:
        raise UnencodableError(
            f"{type(value).__name__} value {value!r:.60} has no canonical encoding; use None, bool, "
            "int, str, bytes, float, tuple, frozenset, Enum or a frozen dataclass of those"
        )


def _remember_plan(value: object, plan: tuple[bytes, tuple[str, ...]] | None) -> None:
    kind = type(value)
    digest_of = inspect.getattr_static(kind, "content_digest", None)
    if (
        hasattr(value, "__dict__")
        or kind.__getattribute__ is not object.__getattribute__
        or hasattr(kind, "__getattr__")
        or not (digest_of is None if plan is not None else isinstance(digest_of, types.FunctionType))
    ):
        return
    if len(_DATACLASS_PLANS) > _PLAN_LIMIT:
        _DATACLASS_PLANS.clear()
    _DATACLASS_PLANS[kind] = plan


def digest(value: object, size: int = 16) -> str:
    """Hex content digest (BLAKE2b, `size` bytes) of the canonical encoding of `value`."""
    return hashlib.blake2b(encode_canonical(value), digest_size=size).hexdigest()
