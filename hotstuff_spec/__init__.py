"""Executable Chained HotStuff specification: pure, deterministic, no I/O, clock or randomness."""

from .config import Config, ExplicitSchedule, RoundRobin
from .encoding import UnencodableError, digest, encode_canonical
from .errors import ConfigError, InvalidMessage, InvalidQC, InvalidTC, MalformedMessage, ViewOutOfRange, WrongSender
from .properties import ALL_PROPERTIES, SAFETY, Property, violations
from .replica import (
    Broadcast,
    Commit,
    Receive,
    ReplicaState,
    Send,
    SetTimer,
    Submit,
    Timeout,
    initial_state,
    step,
)
from .safety_rules import HOTSTUFF, Rules
from .system import (
    HONEST,
    Act,
    Behaviour,
    ClientSubmit,
    Deliver,
    Drop,
    Envelope,
    FireTimeout,
    Forgery,
    HonestReplica,
    InvalidEvent,
    NetworkAdversary,
    NetworkSemantics,
    Outcome,
    Silent,
    SystemModel,
    SystemState,
)
from .two_chain import TWO_CHAIN
from .types import GENESIS, GENESIS_QC, QC, TC, Block, NewView, Proposal, Vote, extends

__all__ = [name for name in dir() if not name.startswith("_")]
