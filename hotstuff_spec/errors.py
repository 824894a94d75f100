"""Typed errors: bad configuration, and messages a replica rejects (leaving its state untouched)."""

from __future__ import annotations


class ConfigError(ValueError):
    """The configuration cannot run the protocol (e.g. n < 3f+1); the message says why."""


class InvalidMessage(ValueError):
    """A delivered message was rejected; the replica's state is exactly as before the delivery."""


class MalformedMessage(InvalidMessage):
    """Wrong type, missing or ill-typed field, or a block whose justify does not match its parent."""


class InvalidQC(InvalidMessage):
    """A QC with duplicate, unknown or too few voters, or a view that does not match its block."""

    def __init__(self, reason: str, *, view: object = None, voters: object = None, quorum: int | None = None):
        super().__init__(reason)
        self.view, self.voters, self.quorum = view, voters, quorum


class InvalidTC(InvalidMessage):
    """A timeout certificate with duplicate, unknown, unsorted or too few signers, high-QC views
    that do not match its signers, or a view other than its proposal's."""

    def __init__(self, reason: str, *, view: object = None, signers: object = None, quorum: int | None = None):
        super().__init__(reason)
        self.view, self.signers, self.quorum = view, signers, quorum


class WrongSender(InvalidMessage):
    """The authenticated sender is not who the message claims (a vote for someone else, a
    proposal from a replica that does not lead that view)."""

    def __init__(self, reason: str, *, sender: object = None, claimed: object = None):
        super().__init__(reason)
        self.sender, self.claimed = sender, claimed


class ViewOutOfRange(InvalidMessage):
    """A view below 1 or too far ahead of the replica's view (more than `Config.view_window`)."""

    def __init__(self, view: object, current: int, window: int):
        super().__init__(f"view {view} is out of range: current view {current}, window {window}")
        self.view, self.current, self.window = view, current, window
