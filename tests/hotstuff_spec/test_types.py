"""Content-addressed blocks: ids are stable across processes and change with any field."""

import os
import pickle
import subprocess
import sys
import textwrap

import pytest

from hotstuff_spec import GENESIS, Block, UnencodableError, encode_canonical

PINNED_GENESIS_ID = "b6c01d90da8cf8ac2faad690185f591d"
PINNED_FIRST_BLOCK_ID = "c9fff381e565136a0f6f1adedeb3da49"  # view 1 by replica 0 on the genesis QC, no commands


def test_genesis_and_first_block_ids_are_pinned(tree):
    assert GENESIS.id == PINNED_GENESIS_ID
    first = Block(parent=GENESIS, view=1, commands=(), justify=tree.qc_for(GENESIS), proposer=0)
    assert first.id == PINNED_FIRST_BLOCK_ID


def test_ids_are_identical_in_another_process_with_another_hash_seed():
    script = textwrap.dedent(
        """
        from hotstuff_spec import GENESIS, GENESIS_QC, QC, Block
        b1 = Block(GENESIS, 1, ("move", 3, frozenset({"a", "b"})), GENESIS_QC, 0)
        b2 = Block(b1, 2, ("x",), QC(1, b1, (0, 1, 2)), 1)
        print(b1.id, b2.id, hash(b2))
        """
    )
    outputs = set()
    for seed in ("0", "1", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        outputs.add(subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True).stdout)
    assert len(outputs) == 1


def test_every_field_changes_the_id(tree):
    base = tree.child(GENESIS, 1, proposer=0, commands=("a",))
    variants = [
        tree.child(GENESIS, 2, proposer=0, commands=("a",)),
        tree.child(GENESIS, 1, proposer=1, commands=("a",)),
        tree.child(GENESIS, 1, proposer=0, commands=("b",)),
        tree.child(GENESIS, 1, proposer=0, commands=("a", "a")),
        Block(GENESIS, 1, ("a",), tree.qc_for(tree.child(GENESIS, 1)), 0),
    ]
    assert len({base.id, *(v.id for v in variants)}) == 1 + len(variants)


def test_blocks_compare_and_hash_by_content(tree):
    a, b = tree.child(GENESIS, 1), tree.child(GENESIS, 1)
    assert a is not b and a == b and hash(a) == hash(b) and len({a, b}) == 1


def test_blocks_survive_pickling(tree):
    block = tree.chain([1, 2, 3])[-1]
    restored = pickle.loads(pickle.dumps(block))
    assert restored == block and restored.parent.parent == block.parent.parent


def test_encoding_distinguishes_types():
    values = [1, "1", b"1", (1,), frozenset({1}), True, None, 1.0, ("1",)]
    assert len({encode_canonical(v) for v in values}) == len(values)


def test_frozenset_encoding_ignores_iteration_order():
    assert encode_canonical(frozenset(["a", "b", "c"])) == encode_canonical(frozenset(["c", "b", "a"]))


def test_unencodable_commands_are_refused():
    with pytest.raises(UnencodableError, match="no canonical encoding"):
        Block(GENESIS, 1, (object(),), None, 0)


def test_ancestors_walk_to_genesis(tree):
    blocks = tree.chain([1, 2, 4])
    assert [b.view for b in blocks[-1].ancestors()] == [4, 2, 1, 0]


def test_messages_hash_alike_in_every_process():
    """Sets of envelopes iterate in hash order, and a reduced search's state count follows that
    order: a message's hash must not depend on the process (before Python 3.12 hash(None), the
    default TC of a proposal and the default vote of a NEW-VIEW, is an address)."""
    import subprocess
    import sys

    code = ("from hotstuff_spec import GENESIS, GENESIS_QC, Block, NewView, Proposal, Vote; "
            "b = Block(parent=GENESIS, view=1, commands=('a',), justify=GENESIS_QC, proposer=0); "
            "print(hash(Proposal(b)), hash(NewView(2, GENESIS_QC, 1)), hash(NewView(2, GENESIS_QC, 1, Vote(b, 1))))")
    hashes = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env={"PYTHONHASHSEED": str(seed)}).stdout for seed in (0, 1, 2)}
    assert len(hashes) == 1
