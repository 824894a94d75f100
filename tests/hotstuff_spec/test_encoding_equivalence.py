"""The encoder's direct paths (exact int/str/tuple, remembered dataclass types) give the same
bytes, and the same errors, as the general encoding they shortcut, kept here verbatim."""

from __future__ import annotations

import dataclasses
import enum
import struct
from dataclasses import dataclass

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hotstuff_spec import GENESIS, GENESIS_QC, QC, Block, UnencodableError, encode_canonical


def _length(n: int) -> bytes:
    return struct.pack(">I", n)


def reference_encoding(value: object) -> bytes:
    """The encoding as first specified (one isinstance chain), the oracle for encode_canonical."""
    out: list[bytes] = []
    _reference(value, out)
    return b"".join(out)


def _reference(value: object, out: list[bytes]) -> None:
    if value is None:
        out.append(b"N")
    elif value is True:
        out.append(b"T")
    elif value is False:
        out.append(b"F")
    elif isinstance(value, enum.Enum):
        raw = (type(value).__qualname__ + "." + value.name).encode()
        out.append(b"E" + _length(len(raw)) + raw)
    elif isinstance(value, int):
        raw = str(value).encode()
        out.append(b"I" + _length(len(raw)) + raw)
    elif isinstance(value, str):
        raw = value.encode("utf-8", "surrogatepass")
        out.append(b"S" + _length(len(raw)) + raw)
    elif isinstance(value, bytes):
        out.append(b"B" + _length(len(value)) + value)
    elif isinstance(value, float):
        out.append(b"D" + struct.pack(">d", value))
    elif isinstance(value, tuple):
        out.append(b"(" + _length(len(value)))
        for item in value:
            _reference(item, out)
    elif isinstance(value, frozenset):
        items = sorted(reference_encoding(item) for item in value)
        out.append(b"{" + _length(len(items)))
        out.extend(_length(len(item)) + item for item in items)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        digest_of = getattr(value, "content_digest", None)
        if callable(digest_of):
            raw = digest_of().encode()
            out.append(b"B" + _length(len(raw)) + raw)
            return
        name = type(value).__qualname__.encode()
        fields = dataclasses.fields(value)
        out.append(b"C" + _length(len(name)) + name + _length(len(fields)))
        for field in fields:
            _reference(field.name, out)
            _reference(getattr(value, field.name), out)
    else:
        raise UnencodableError("no canonical encoding")


class Colour(enum.IntEnum):
    RED = 1


class Name(str):
    pass


class Pair(tuple):
    pass


@dataclass(frozen=True, slots=True)
class Point:
    x: object
    y: object


@dataclass(frozen=True)
class Loose:  # instances have a __dict__: never remembered, always the general path
    a: object


@dataclass(frozen=True, slots=True)
class Named:
    label: object

    @property
    def content_digest(self):  # a property, not a method: whatever it returns decides per instance
        return self.label


B1 = Block(GENESIS, 1, ("a",), GENESIS_QC, 0)
QC1 = QC(1, B1, (0, 1, 2))

atoms = st.one_of(
    st.none(), st.booleans(), st.integers(), st.text(), st.binary(), st.floats(allow_nan=False),
    st.sampled_from([Colour.RED, Name("x"), Pair((1, "a")), GENESIS, B1, QC1, GENESIS_QC, 1.0]),
)
values = st.recursive(
    atoms,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4).map(tuple),
        st.frozensets(st.one_of(st.integers(), st.text()), max_size=3),
        st.builds(Point, inner, inner),
        st.builds(Loose, inner),
        st.builds(Named, st.one_of(st.none(), st.text(max_size=3))),
    ),
    max_leaves=12,
)


def _outcome(encode, value):
    try:
        return encode(value)
    except UnencodableError:
        return UnencodableError


@given(values)
def test_encoding_matches_the_general_path(value):
    # twice: the first call may remember a dataclass type, the second then takes the direct path
    expected = _outcome(reference_encoding, value)
    assert _outcome(encode_canonical, value) == expected
    assert _outcome(encode_canonical, value) == expected


def test_block_ids_and_unencodable_values_are_unchanged():
    for value in [("block", B1.id, 2, (1,), QC1, 1), Point(QC1, (B1, Colour.RED, True))]:
        assert encode_canonical(value) == encode_canonical(value) == reference_encoding(value)
    for bad in [object(), (1, [2]), Point(1, {3})]:
        with pytest.raises(UnencodableError, match="no canonical encoding"):
            encode_canonical(bad)
