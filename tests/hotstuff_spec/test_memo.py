"""The opt-in validation memos (hotstuff_spec.memo) answer exactly as the plain checks, errors included."""

import random
from dataclasses import replace

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adversaries.scenario import Scenario
from hotstuff_spec import GENESIS, GENESIS_QC, HOTSTUFF, QC, Block, Config, Deliver, Envelope, NewView, Proposal, Vote
from hotstuff_spec.memo import MEMOISED, MemoisedValidation
from hotstuff_spec.validation import PLAIN, check_block_shape, check_qc

CONFIG = Config(4, 1)
JUNK = st.sampled_from([None, True, -1, 0, "x", 1.5, (1, 2), GENESIS, GENESIS_QC])
VIEWS = st.sampled_from([-1, 0, 1, 2, 3, 4, 5, 9, "3", None, True])
VOTERS = st.sampled_from([(0, 1, 2), (1, 2, 3), (0, 1, 1), (2, 1, 0), (0, 1), (0, 1, 2, 3), (0, 1, 9), (), None])
IDS = st.sampled_from([0, 1, 2, 3, -1, 9, None, True])


def well_formed_child(parent: Block, view: int) -> Block:
    justify = GENESIS_QC if parent == GENESIS else QC(parent.view, parent, (0, 1, 2))
    return Block(parent, view, (), justify, (view - 1) % 4)


def blocks_and_qcs(leaf):
    """Hostile blocks over `leaf` (blocks or QCs below): mostly plausible, sometimes junk."""
    qcs = st.one_of(st.just(GENESIS_QC), st.builds(QC, VIEWS, leaf, VOTERS),
                    leaf.map(lambda b: QC(b.view, b, (0, 1, 2)) if isinstance(b, Block) and isinstance(b.view, int) else GENESIS_QC),
                    JUNK)
    blocks = st.one_of(
        st.builds(Block, leaf, VIEWS, st.sampled_from([(), ("a",), None]), qcs, IDS),
        st.builds(lambda b, v: well_formed_child(b, b.view + v) if isinstance(b, Block) and isinstance(b.view, int) else b,
                  leaf, st.sampled_from([1, 2, 0, -1])),
    )
    return st.one_of(blocks, qcs)


VALUES = st.recursive(st.sampled_from([GENESIS, well_formed_child(GENESIS, 1)]), blocks_and_qcs, max_leaves=6)


def verdict(check, *args):
    """What a check did: None, or the type and message of what it raised."""
    try:
        check(*args)
    except Exception as error:  # noqa: BLE001  (comparing whatever is raised is the point)
        return type(error).__name__, str(error)
    return None


def verdicts(validation, value):
    return (verdict(validation.block_shape, CONFIG, value), verdict(validation.qc, CONFIG, HOTSTUFF, value),
            verdict(validation.block_shape, Config(4, 1, replicas=(0, 1, 2, 7)), value))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(values=st.lists(VALUES, min_size=1, max_size=6))
def test_memoised_checks_answer_as_the_plain_checks(values):
    memo = MemoisedValidation()
    for value in values + values:  # the second round asks the memo what it has remembered
        parts = [value, getattr(value, "parent", None), getattr(value, "justify", None), getattr(value, "block", None)]
        for part in parts:
            assert verdicts(memo, part) == verdicts(PLAIN, part)
    assert verdict(check_block_shape, CONFIG, values[0]) == verdict(PLAIN.block_shape, CONFIG, values[0])
    assert verdict(check_qc, CONFIG, HOTSTUFF, values[0]) == verdict(PLAIN.qc, CONFIG, HOTSTUFF, values[0])


def test_a_small_memo_that_clears_answers_alike():
    memo = MemoisedValidation(limit=2)
    blocks = [GENESIS]
    for view in range(1, 12):
        blocks.append(well_formed_child(blocks[-1], view))
    bad = Block(blocks[5], 7, (), QC(5, blocks[4], (0, 1, 2)), 2)  # justify for the wrong parent
    for value in blocks[1:] + [bad, Proposal(bad), Vote(bad, 1)] + blocks[1:]:
        assert verdicts(memo, value) == verdicts(PLAIN, value)


def tampered(rng: random.Random, message):
    """A copy of an in-flight message with one field made wrong (or, sometimes, left right)."""
    if isinstance(message, Proposal):
        block = message.block
        return Proposal(Block(block.parent, block.view + rng.choice([0, 1, -1, 3]), block.commands, block.justify,
                              rng.choice([block.proposer, (block.proposer + 1) % 4])))
    if isinstance(message, Vote):
        return Vote(message.block, rng.choice([message.voter, (message.voter + 1) % 4, 9]))
    if isinstance(message, NewView):
        qc = message.qc
        voters = rng.choice([qc.voters, (0, 1), (2, 1, 0), (0, 1, 1)])
        return NewView(message.view + rng.choice([0, 1, -1]), QC(qc.view, qc.block, voters), message.sender, message.vote)
    return message


def walk(model, seed: int, steps: int = 200):
    """A random walk that also delivers tampered copies of messages: the (state, rejection) after each step."""
    rng = random.Random(seed)
    state, seen = model.initial_state(), []
    for _ in range(steps):
        events = model.enabled_events(state)
        if not events:
            break
        event = rng.choice(events)
        if isinstance(event, Deliver) and rng.random() < 0.4:
            envelope = event.envelope
            forged = Envelope(envelope.src, envelope.dst, envelope.seq, tampered(rng, envelope.message))
            state = replace(state, in_flight=state.in_flight | {forged})
            event = Deliver(forged)
        state, outcome = model.apply(state, event)
        rejected = outcome.rejected
        seen.append((state, None if rejected is None else (type(rejected).__name__, str(rejected))))
    return seen


def test_random_walks_with_and_without_memos_agree():
    rejections = 0
    for byzantine in ({}, {1: "mutator"}, {1: "equivocating-leader"}, {2: "view-jumper"}):
        memoised = Scenario.make(4, byzantine=byzantine, network={"timeouts": "always", "lossy": True}).model()
        assert memoised.config.validation is MEMOISED  # scenarios opt in
        plain = replace(memoised, config=replace(memoised.config, validation=PLAIN))
        for seed in range(3):
            expected = walk(plain, seed)
            assert walk(memoised, seed) == expected
            rejections += sum(rejected is not None for _, rejected in expected)
    assert rejections > 50  # the walks do exercise the errors
