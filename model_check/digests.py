"""A digest of a state equal in every process exactly when the states are equal: what partitions agree on across processes and machines."""

from __future__ import annotations

import dataclasses
import enum
import hashlib
from collections.abc import Hashable

from hotstuff_spec.encoding import encode_canonical

_LEAVES = (type(None), bool, int, str, bytes, float)
_DIGEST_CACHE: dict = {}  # value -> digest, per process: states share most of their parts
_DIGEST_CACHE_LIMIT = 200_000


def stable_digest(value: object) -> bytes:
    """A digest of `value` equal in every process exactly when the values are equal: the
    canonical encoding of hotstuff_spec.encoding (same types: tuples, frozensets, frozen
    dataclasses, enums, scalars), built Merkle-style from the digests of the parts, which are
    cached, so that a successor state, which shares all but a few parts with its parent, costs a
    few encodings rather than a walk of the whole state. (Python's `hash` will not do: it is
    salted for str and bytes and, before 3.12, by address for None.) Values equal only across
    types (1 == True == 1.0) are told apart, as by the canonical encoding."""
    kind = type(value)
    if kind in _LEAVES or isinstance(value, enum.Enum):
        return encode_canonical(value)
    known = _DIGEST_CACHE.get(value)
    if known is not None:
        return known
    if isinstance(value, tuple):  # a NamedTuple equals the plain tuple of its fields, and digests alike
        raw = b"(" + _framed_all(stable_digest(item) for item in value)
    elif kind is frozenset:
        raw = b"{" + _framed_all(sorted(stable_digest(item) for item in value))
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        content = getattr(value, "content_digest", None)
        if callable(content):  # spec blocks: their id already is a digest of their content
            raw = b"#" + content().encode()
        else:
            raw = b"D" + _framed(type(value).__qualname__.encode()) + _framed_all(
                stable_digest(getattr(value, f.name)) for f in dataclasses.fields(value))
    else:
        raise TypeError(f"{kind.__name__} value {value!r:.60} has no process-stable digest; give the model a "
                        "`fingerprint(state)` returning bytes, or states of tuples, frozensets, frozen dataclasses and scalars")
    digest = hashlib.blake2b(raw, digest_size=16).digest()
    if len(_DIGEST_CACHE) >= _DIGEST_CACHE_LIMIT:
        _DIGEST_CACHE.clear()
    _DIGEST_CACHE[value] = digest
    return digest


def _framed(raw: bytes) -> bytes:
    return len(raw).to_bytes(4, "big") + raw


def _framed_all(parts) -> bytes:
    parts = list(parts)
    return len(parts).to_bytes(4, "big") + b"".join(_framed(part) for part in parts)


def partition_of(key: Hashable, partitions: int) -> int:
    """The partition owning a fingerprint, the same in every process (bytes fingerprints, such as
    a model's blake2b digests, are used as they are)."""
    if partitions == 1:
        return 0
    raw = key if isinstance(key, bytes) else stable_digest(key)
    return int.from_bytes(hashlib.blake2b(raw, digest_size=8).digest(), "big") % partitions
