"""Static configuration of a HotStuff deployment: replicas, fault bound and leader schedule."""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import ConfigError
from .types import ReplicaId, View
from .validation import PLAIN, Validation


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class RoundRobin:
    """leader(v) = replicas[(v - 1) mod n]: view 1 is led by the first replica."""

    def leader(self, replicas: tuple[ReplicaId, ...], view: View) -> ReplicaId:
        return replicas[(view - 1) % len(replicas)]

    def named_leaders(self) -> tuple[ReplicaId, ...]:
        return ()


@dataclass(frozen=True, slots=True)
class ExplicitSchedule:
    """Leaders of views 1..len(leaders) given explicitly (Twins scenarios), then round-robin."""

    leaders: tuple[ReplicaId, ...]

    def leader(self, replicas: tuple[ReplicaId, ...], view: View) -> ReplicaId:
        if 1 <= view <= len(self.leaders):
            return self.leaders[view - 1]
        return RoundRobin().leader(replicas, view)

    def named_leaders(self) -> tuple[ReplicaId, ...]:
        return self.leaders


@dataclass(frozen=True, slots=True)
class Config:
    """n replicas tolerating f Byzantine ones (n >= 3f+1).

    view_window: how far ahead of its own view (after syncing to the QCs it carries) a message's
    view may be before a replica rejects it as out of range.
    batch_size: at most this many pending commands go into one proposed block.
    validation: how replicas run their checks of delivered values: `validation.PLAIN`, or the
    opt-in memo layer `memo.MEMOISED` (same answers; not part of the value: no compare, no repr).
    """

    n: int
    f: int
    replicas: tuple[ReplicaId, ...] | None = None
    leader_schedule: RoundRobin | ExplicitSchedule = field(default_factory=RoundRobin)
    view_window: int = 100
    batch_size: int = 1
    validation: Validation = field(default=PLAIN, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not _is_int(self.n) or self.n < 1:
            raise ConfigError(f"n must be a positive integer, got {self.n!r}")
        if not _is_int(self.f) or self.f < 0:
            raise ConfigError(f"f must be a non-negative integer, got {self.f!r}")
        if self.n < 3 * self.f + 1:
            raise ConfigError(
                f"n must be at least 3f+1 = {3 * self.f + 1} to tolerate f={self.f} Byzantine replicas, got n={self.n}"
            )
        replicas = tuple(range(self.n)) if self.replicas is None else tuple(self.replicas)
        if not all(_is_int(r) for r in replicas):
            raise ConfigError(f"replica ids must be integers, got {replicas!r}")
        if len(set(replicas)) != len(replicas):
            duplicates = sorted({r for r in replicas if replicas.count(r) > 1})
            raise ConfigError(f"duplicate replica ids {duplicates}")
        if len(replicas) != self.n:
            raise ConfigError(f"{len(replicas)} replica ids given for n={self.n}")
        object.__setattr__(self, "replicas", replicas)
        unknown = [r for r in self.leader_schedule.named_leaders() if r not in replicas]
        if unknown:
            raise ConfigError(f"leader schedule names unknown replica ids {unknown}; replicas are {list(replicas)}")
        if not _is_int(self.view_window) or self.view_window < 1:
            raise ConfigError(f"view_window must be a positive integer, got {self.view_window!r}")
        if not _is_int(self.batch_size) or self.batch_size < 0:
            raise ConfigError(f"batch_size must be a non-negative integer, got {self.batch_size!r}")

    def leader(self, view: View) -> ReplicaId:
        """getLeader() of Alg. 5 for `view`."""
        return self.leader_schedule.leader(self.replicas, view)

    def is_replica(self, replica: object) -> bool:
        return _is_int(replica) and replica in self.replicas
