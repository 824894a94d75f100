"""Validation remembers valid blocks and QCs; what it remembers never lets through what a
different configuration or quorum rule rejects."""

from dataclasses import replace

import pytest

from hotstuff_spec import GENESIS, GENESIS_QC, HOTSTUFF, QC, Block, Config, InvalidMessage
from hotstuff_spec.validation import check_block_shape, check_qc


def _two_voter_qc() -> QC:
    block = Block(parent=GENESIS, view=1, commands=(), justify=GENESIS_QC, proposer=3)
    return QC(view=1, block=block, voters=(0, 1))


def test_a_qc_valid_under_a_smaller_quorum_is_still_rejected_under_the_byzantine_quorum():
    qc = _two_voter_qc()
    config = Config(4, 1)
    two = replace(HOTSTUFF, quorum_size=lambda n, f: 2 * f)
    for _ in range(2):  # the second round is answered from what the first remembered
        check_qc(config, two, qc)
        with pytest.raises(InvalidMessage, match="fewer than the quorum of 3"):
            check_qc(config, HOTSTUFF, qc)


def test_a_block_valid_for_one_replica_set_is_still_rejected_for_another():
    block = _two_voter_qc().block
    check_block_shape(Config(4, 1), block)
    with pytest.raises(InvalidMessage, match="proposer 3 is not a replica"):
        check_block_shape(Config(4, 1, replicas=(0, 1, 2, 7)), block)
    check_block_shape(Config(4, 1), block)


def test_a_rejected_qc_is_rejected_every_time():
    block = _two_voter_qc().block
    unsorted = QC(view=1, block=block, voters=(2, 1, 0))
    for _ in range(3):
        with pytest.raises(InvalidMessage, match="not in canonical"):
            check_qc(Config(4, 1), HOTSTUFF, unsorted)
