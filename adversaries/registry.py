"""Names for behaviours and network adversaries, so that scenarios and CLI flags can refer to them.

The tables are literal: built here from the modules that define the behaviours and network
adversaries, which know nothing of this module, so a name resolves whatever was imported before.
A scenario file names a behaviour as {"strategy": NAME, "params": {...}} and gets
`BEHAVIOURS[NAME](**params)`.
"""

from __future__ import annotations

from collections.abc import Callable

from hotstuff_spec import HonestReplica, Silent
from hotstuff_spec.system import Behaviour, NetworkAdversary

from .gst import GlobalStabilisation
from .network import FaultyNetwork, delaying_before_gst, lossy_before_gst, partitioned
from .strategies import STRATEGIES

BEHAVIOURS: dict[str, Callable[..., Behaviour]] = {"honest": HonestReplica, "silent": Silent, **STRATEGIES}
NETWORK_ADVERSARIES: dict[str, Callable[..., NetworkAdversary]] = {
    "faulty": FaultyNetwork,
    "partitions": partitioned,
    "drops": lossy_before_gst,
    "delays": delaying_before_gst,
    "gst": GlobalStabilisation,
}


def _make(table: dict, kind: str, name: str, params: dict | None):
    if name not in table:
        raise KeyError(f"unknown {kind} {name!r}; known: {', '.join(sorted(table)) or 'none'}")
    try:
        return table[name](**(params or {}))
    except TypeError as error:
        raise ValueError(f"{kind} {name!r}: bad parameters {params}: {error}") from None


def make_behaviour(name: str, params: dict | None = None) -> Behaviour:
    return _make(BEHAVIOURS, "strategy", name, params)


def make_network_adversary(name: str, params: dict | None = None) -> NetworkAdversary:
    return _make(NETWORK_ADVERSARIES, "network adversary", name, params)
