"""z3 proofs: quorum intersection for every n >= 3f+1, and bounded symbolic safety of the rules.

(a) Quorum intersection is proven over the integers for unbounded n and f: two sets of n-f
    replicas out of n share at least n-2f >= f+1 (inclusion-exclusion), so at least one honest
    one. For n = 3f the solver returns a countermodel (two quorums sharing only f replicas, all
    of which may be Byzantine).
(b) Bounded symbolic safety: a symbolic encoding of the voting, locking and commit rules over a
    small block tree (views 1..V, each block's parent is any earlier block), with n replicas, f of
    them Byzantine (they vote for anything). z3 searches for two conflicting committed blocks; the
    rules are proven safe within the bound when it answers unsat. The encoding's rule predicates
    are checked against the executable `Rules` on sampled inputs (tests/model_check/test_proofs.py),
    so the proof is about the spec we run.
(c) The two-chain lock argument (two_chain.TWO_CHAIN, Jolteon / DiemBFT v4): the same block tree,
    votes guarded by a timeout certificate instead of a lock, and a two-chain commit; the TC's honest
    entries are each signer's highest QC when it timed out, which is at least the QC of every block
    it voted for in an earlier view. Rules with timeout certificates get this encoding
    (`encoding_of`), in the differential check too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import z3


@dataclass
class ProofResult:
    name: str
    proven: bool
    seconds: float
    detail: str
    countermodel: dict | None = None


def prove_quorum_intersection() -> ProofResult:
    """For all n, f >= 0 with n >= 3f+1 and any two quorums Q1, Q2 of size n-f:
    |Q1 ∩ Q2| >= |Q1| + |Q2| - n = n - 2f >= f+1. Asked as: is there a counterexample?"""
    started = time.perf_counter()
    n, f, inter = z3.Ints("n f intersection")
    solver = z3.Solver()
    q = n - f
    # |Q1 ∩ Q2| is at least |Q1| + |Q2| - n and at most min(|Q1|, |Q2|); any value in between is realisable.
    solver.add(f >= 0, n >= 3 * f + 1, inter >= 2 * q - n, inter <= q, inter >= 0, inter <= f)
    verdict = solver.check()
    proven = verdict == z3.unsat
    return ProofResult("QuorumIntersection(n >= 3f+1)", proven, time.perf_counter() - started,
                       "any two quorums of n-f replicas share at least f+1 replicas, so they always share an honest one" if proven
                       else f"counterexample: {solver.model()}")


def quorum_countermodel(f_value: int = 1) -> ProofResult:
    """n = 3f: two quorums of 2f replicas that share only f replicas (possibly all Byzantine).
    The sets are Boolean membership vectors, so the countermodel names the replicas."""
    started = time.perf_counter()
    n_value = 3 * f_value
    q1 = [z3.Bool(f"q1_{i}") for i in range(n_value)]
    q2 = [z3.Bool(f"q2_{i}") for i in range(n_value)]
    byzantine = [z3.Bool(f"byz_{i}") for i in range(n_value)]
    size = n_value - f_value

    def count(bits):
        return z3.Sum([z3.If(b, 1, 0) for b in bits])

    solver = z3.Optimize()
    solver.add(count(q1) == size, count(q2) == size, count(byzantine) <= f_value)
    # every replica in both quorums is Byzantine: no honest replica links them
    solver.add(z3.And([z3.Implies(z3.And(q1[i], q2[i]), byzantine[i]) for i in range(n_value)]))
    # replicas are interchangeable: fix Q1 to the first n-f and prefer low ids (a deterministic answer)
    solver.add(z3.And([q1[i] == (i < size) for i in range(n_value)]))
    solver.minimize(z3.Sum([z3.If(q2[i], i, 0) + z3.If(byzantine[i], i, 0) for i in range(n_value)]))
    verdict = solver.check()
    seconds = time.perf_counter() - started
    if verdict != z3.sat:
        return ProofResult(f"QuorumCountermodel(n=3f, f={f_value})", False, seconds, "no countermodel found")
    model = solver.model()
    members = {
        "n": n_value, "f": f_value,
        "Q1": [i for i in range(n_value) if z3.is_true(model.eval(q1[i]))],
        "Q2": [i for i in range(n_value) if z3.is_true(model.eval(q2[i]))],
        "byzantine": [i for i in range(n_value) if z3.is_true(model.eval(byzantine[i]))],
    }
    shared = sorted(set(members["Q1"]) & set(members["Q2"]))
    return ProofResult(f"QuorumCountermodel(n=3f, f={f_value})", True, seconds,
                       f"n={n_value}: Q1={members['Q1']}, Q2={members['Q2']} share {shared}, all Byzantine {members['byzantine']}",
                       members)


# ----------------------------------------------------------------------------- symbolic rules


def z3_extends(parent, block: int, ancestor) -> z3.BoolRef:
    """`block` (a concrete index) extends `ancestor` (symbolic index) in the tree given by the
    symbolic `parent` array of block indices (index 0 is genesis; parent[b] < b)."""
    chain = [z3.IntVal(block)]
    current = z3.IntVal(block)
    for _ in range(block):
        current = z3.If(current == 0, z3.IntVal(0), z3.Select(parent, current))
        chain.append(current)
    return z3.Or([c == ancestor for c in chain])


def z3_safe_node(block_extends_lock: z3.BoolRef, justify_view: z3.ArithRef, lock_view: z3.ArithRef) -> z3.BoolRef:
    """Alg. 4 line 16 as in hotstuff_spec.safety_rules.safe_node."""
    return z3.Or(block_extends_lock, justify_view > lock_view)


def z3_fresh_vote(view: z3.ArithRef, last_voted_view: z3.ArithRef) -> z3.BoolRef:
    return view > last_voted_view


def z3_commits(b2_parent, b1, b1_parent, b0, v2, v1, v0) -> z3.BoolRef:
    """commit_on_consecutive_three_chain: b'' -> b' -> b direct parents in consecutive views."""
    return z3.And(b2_parent == b1, b1_parent == b0, v2 == v1 + 1, v1 == v0 + 1)


def z3_lock_after(lock_view, two_chain_view):
    """lock_on_two_chain, on views: the lock moves to b' when b'.view > b_lock.view."""
    return z3.If(two_chain_view > lock_view, two_chain_view, lock_view)


def block_views(views: int, per_view: int = 2) -> list[int]:
    """Views of the symbolic blocks: index 0 is genesis (view 0), then `per_view` blocks for each
    view 1..views (equivocation: several blocks may share a view), ordered by view."""
    return [0] + [v for v in range(1, views + 1) for _ in range(per_view)]


class SymbolicTree:
    """The block tree both bounded proofs share: block 0 is genesis, then `per_view` blocks in each
    of views 1..`views`; block b has a symbolic parent p(b) of a lower view, certified (`quorum` of
    the n replicas' symbolic votes) or genesis, since b's justify QC certifies it."""

    def __init__(self, n: int, quorum: int, views: int, per_view: int) -> None:
        self.view = view = block_views(views, per_view)
        self.count = count = len(view)
        self.parent = z3.Array("parent", z3.IntSort(), z3.IntSort())
        self.solver = z3.Solver()
        self.votes = votes = {(r, b): z3.Bool(f"vote_{r}_{b}") for r in range(n) for b in range(1, count)}
        self.certified = {b: z3.Sum([z3.If(votes[(r, b)], 1, 0) for r in range(n)]) >= quorum for b in range(1, count)}
        for b in range(1, count):
            lower = [c for c in range(count) if view[c] < view[b]]
            self.solver.add(z3.Or([self.p(b) == c for c in lower]))
            self.solver.add(z3.Or([self.p(b) == 0] + [z3.And(self.p(b) == c, self.certified[c]) for c in lower if c != 0]))

    def p(self, b):
        return z3.Select(self.parent, b)

    def view_of(self, index):
        return z3.Sum([z3.If(index == c, self.view[c], 0) for c in range(self.count)])

    def conflicting_commits(self, committed, name: str, proven: str, started: float) -> ProofResult:
        """Ask whether two blocks for which `committed(b)` holds conflict (neither extends the other):
        unsat proves the rules safe within the bound, sat names the parents of a counterexample tree."""
        view, count = self.view, self.count
        conflicts = []
        for a in range(1, count):
            for b in range(a + 1, count):
                high, low = (a, b) if view[a] >= view[b] else (b, a)
                conflicts.append(z3.And(committed(a), committed(b), z3.Not(z3_extends(self.parent, high, low))))
        self.solver.add(z3.Or(conflicts) if conflicts else z3.BoolVal(False))
        verdict = self.solver.check()
        seconds = time.perf_counter() - started
        if verdict == z3.unsat:
            return ProofResult(name, True, seconds, proven)
        if verdict == z3.sat:
            model = self.solver.model()
            tree = {b: model.eval(self.p(b)).as_long() for b in range(1, count)}
            return ProofResult(name, False, seconds, f"conflicting commits possible: parents {tree}")
        return ProofResult(name, False, seconds, f"solver answered {verdict}")


def prove_bounded_safety(n: int, f: int, views: int, per_view: int = 2, quorum: int | None = None,
                         lock_check: bool = True, commit: str = "three-chain") -> ProofResult:
    """No two conflicting blocks commit, over every block tree with `per_view` blocks in each of
    views 1..`views`, every vote pattern of n-f honest replicas that follows the rules, and
    arbitrary votes by f Byzantine replicas.

    The encoding (an over-approximation of the replica, so unsat is a proof):
    - block b has a symbolic parent p(b) of a lower view; its justify QC certifies p(b), so p(b)
      is certified (n-f votes) or genesis;
    - an honest replica votes at most once per view (is_fresh_vote) and only when safe_node holds
      against its lock at that time: b extends the lock, or view(p(b)) > view(lock);
    - its lock in view v is genesis or b' = p(b'') for some certified b'' of a lower view it may
      have observed; locks never move down, and after voting for b (which shows QC(p(b))) it is
      at least p(p(b)) (lock_on_two_chain);
    - b is committed when a certified b'' has p(b'') = b', p(b') = b in consecutive views
      (commit_on_consecutive_three_chain); any replica may have observed that QC.
    Asked: do two committed blocks conflict (neither extends the other)?

    quorum, lock_check=False (safe_node always true) and commit="two-chain" encode mutants of the
    corpus: the solver must then find conflicting commits (the encoding is not vacuous).
    """
    started = time.perf_counter()
    quorum = n - f if quorum is None else quorum
    tree = SymbolicTree(n, quorum, views, per_view)
    solver, view, count, parent, p, view_of, votes, certified = (
        tree.solver, tree.view, tree.count, tree.parent, tree.p, tree.view_of, tree.votes, tree.certified)
    honest = range(n - f)  # replicas n-f..n-1 are Byzantine: their votes are unconstrained
    lock = {(r, v): z3.Int(f"lock_{r}_{v}") for r in honest for v in range(1, views + 2)}
    for r in honest:
        for v in range(1, views + 2):
            options = [lock[(r, v)] == 0]
            options += [z3.And(certified[b2], lock[(r, v)] == p(b2)) for b2 in range(1, count) if view[b2] < v]
            solver.add(z3.Or(options))
            if v > 1:
                solver.add(view_of(lock[(r, v)]) >= view_of(lock[(r, v - 1)]))
        for v in range(1, views + 1):
            solver.add(z3.Sum([z3.If(votes[(r, b)], 1, 0) for b in range(1, count) if view[b] == v]) <= 1)
        for b in range(1, count):
            held = lock[(r, view[b])]
            if lock_check:
                solver.add(z3.Implies(votes[(r, b)], z3_safe_node(z3_extends(parent, b, held), view_of(p(b)), view_of(held))))
            for later in range(view[b] + 1, views + 2):
                solver.add(z3.Implies(z3.And(votes[(r, b)], p(b) != 0), view_of(lock[(r, later)]) >= view_of(p(p(b)))))

    def committed(b0: int) -> z3.BoolRef:
        if commit == "two-chain":  # commit_two_chain: b' commits once a certified b'' is its child
            options = [z3.And(certified[b2], p(b2) == b0) for b2 in range(1, count) if view[b2] > view[b0]]
            return z3.Or(options) if options else z3.BoolVal(False)
        options = [z3.And(certified[b2], z3_commits(p(b2), b1, p(b1), b0, view[b2], view[b1], view[b0]))
                   for b2 in range(1, count) for b1 in range(1, count)
                   if view[b2] == view[b1] + 1 and view[b1] == view[b0] + 1]
        return z3.Or(options) if options else z3.BoolVal(False)

    variant = "" if (quorum == n - f and lock_check and commit == "three-chain") else f", quorum={quorum}, lock_check={lock_check}, commit={commit}"
    name = f"BoundedAgreement(n={n}, f={f}, views={views}, {per_view} blocks per view{variant})"
    return tree.conflicting_commits(committed, name, f"no two conflicting blocks commit within {views} views", started)


# ----------------------------------------------------------------------------- two-chain (Jolteon)


def z3_commits_two_chain(b2_parent, b1, v2, v1, consecutive: bool = True) -> z3.BoolRef:
    """commit_on_consecutive_two_chain: b'' -> b' direct parent in consecutive views."""
    return z3.And(b2_parent == b1, v2 == v1 + 1) if consecutive else b2_parent == b1


def z3_safe_to_vote(view, justify_view, has_tc, tc_view, tc_high, high_qc_check: bool = True) -> z3.BoolRef:
    """consecutive_or_certified_extension: the QC is of the previous view, or a TC for the block's
    view whose highest reported QC the block's QC reaches (without the check: any TC for the view)."""
    certified = z3.And(has_tc, tc_view == view)
    if high_qc_check:
        certified = z3.And(certified, justify_view >= tc_high)
    return z3.Or(justify_view + 1 == view, certified)


def prove_two_chain_safety(n: int, f: int, views: int, per_view: int = 2, tc_rule: bool = True,
                           high_qc_check: bool = True, consecutive: bool = True) -> ProofResult:
    """No two conflicting blocks commit under the two-chain rules (TWO_CHAIN), over every block tree
    with `per_view` blocks in each of views 1..`views`, every TC a leader can attach, every vote
    pattern of the n-f honest replicas that follows the rules, and arbitrary votes and timeouts by
    the f Byzantine ones.

    The encoding (an over-approximation of the replica, so unsat is a proof):
    - blocks, parents and certification as in prove_bounded_safety;
    - an honest replica votes at most once per view, and for b only if safe_to_vote holds: p(b) is of
      the previous view, or b's proposal carries a TC for view(b) whose highest entry is at most
      view(p(b)) (no lock comparison: DiemBFT v4 safe_to_vote);
    - a TC for view v has n-f signers; an honest signer r timed out into v reporting high(r, v) < v,
      and high(r, v) >= view(p(b)) for every b of a view below v that r voted for (it voted before
      timing out: a replica in view v votes for no block of a lower view, and voting for b showed it
      QC(p(b))); the TC's highest entry is at least each honest entry (Byzantine entries are free);
    - b' is committed when a certified b'' has p(b'') = b' and view(b'') = view(b') + 1.
    Asked: do two committed blocks conflict?

    tc_rule=False (votes need no TC: the no-TC mutant), high_qc_check=False and consecutive=False
    encode the mutants of the corpus: the solver must then find conflicting commits.
    """
    started = time.perf_counter()
    quorum = n - f
    tree = SymbolicTree(n, quorum, views, per_view)
    solver, view, count, p, view_of, votes, certified = (
        tree.solver, tree.view, tree.count, tree.p, tree.view_of, tree.votes, tree.certified)
    honest = range(n - f)
    high = {(r, v): z3.Int(f"high_{r}_{v}") for r in honest for v in range(2, views + 1)}
    timed_out = {(r, v): z3.Bool(f"timeout_{r}_{v}") for r in honest for v in range(2, views + 1)}
    for (r, v), reported in high.items():
        solver.add(reported >= 0, reported < v)
        for b in range(1, count):
            if view[b] < v:
                solver.add(z3.Implies(z3.And(timed_out[(r, v)], votes[(r, b)]), reported >= view_of(p(b))))
    has_tc = {b: z3.Bool(f"tc_{b}") for b in range(1, count)}
    tc_high = {b: z3.Int(f"tc_high_{b}") for b in range(1, count)}
    for b in range(1, count):
        if view[b] < 2:  # view 1 is entered on the genesis QC: no TC
            solver.add(z3.Not(has_tc[b]))
            continue
        signs = [z3.Bool(f"tc_signer_{b}_{r}") for r in range(n)]
        solver.add(z3.Implies(has_tc[b], z3.Sum([z3.If(s, 1, 0) for s in signs]) >= quorum))
        for r in honest:
            solver.add(z3.Implies(z3.And(has_tc[b], signs[r]),
                                  z3.And(timed_out[(r, view[b])], tc_high[b] >= high[(r, view[b])])))
    for r in honest:
        for v in range(1, views + 1):
            solver.add(z3.Sum([z3.If(votes[(r, b)], 1, 0) for b in range(1, count) if view[b] == v]) <= 1)
        if tc_rule:
            for b in range(1, count):
                solver.add(z3.Implies(votes[(r, b)], z3_safe_to_vote(view[b], view_of(p(b)), has_tc[b], view[b], tc_high[b],
                                                                     high_qc_check)))

    def committed(b1: int) -> z3.BoolRef:
        options = [z3.And(certified[b2], z3_commits_two_chain(p(b2), b1, view[b2], view[b1], consecutive))
                   for b2 in range(1, count) if view[b2] > view[b1]]
        return z3.Or(options) if options else z3.BoolVal(False)

    mutated = (not tc_rule, not high_qc_check, not consecutive)
    variant = "" if not any(mutated) else f", tc_rule={tc_rule}, high_qc_check={high_qc_check}, consecutive={consecutive}"
    name = f"TwoChainAgreement(n={n}, f={f}, views={views}, {per_view} blocks per view{variant})"
    return tree.conflicting_commits(committed, name, f"no two conflicting blocks commit within {views} views under the two-chain rules",
                                    started)


def encoding_of(rules) -> str:
    """Which symbolic encoding describes `rules`: "two-chain" for rules with timeout certificates,
    else "three-chain" (HotStuff's). The differential check says whether it really does."""
    return "two-chain" if rules.timeout_certificates else "three-chain"


def prove_rules_safety(rules, n: int, f: int, views: int) -> ProofResult:
    """The bounded Agreement proof in the encoding of `rules` (encoding_of)."""
    if encoding_of(rules) == "two-chain":
        return prove_two_chain_safety(n, f, views)
    return prove_bounded_safety(n, f, views)


# ----------------------------------------------------------------------------- differential check


def differential_check(samples: int = 2000, seed: int = 0, max_view: int = 6, rules=None) -> dict[str, int]:
    """Evaluate the SMT rule predicates on concrete inputs and compare them with the executable
    `Rules` (HOTSTUFF by default): safe_node, lock_on_two_chain, commit_on_consecutive_three_chain,
    fresh_view and byzantine_quorum; for rules with timeout certificates the two-chain encoding's
    (no lock comparison, lock_on_one_chain, commit_on_consecutive_two_chain and safe_to_vote on
    sampled TCs). Block trees are valid ones (justify QC on the parent, as check_block_shape
    demands). Returns the number of agreeing samples per rule; raises AssertionError naming the
    first disagreement."""
    import random

    from hotstuff_spec import GENESIS, HOTSTUFF, QC

    rules = HOTSTUFF if rules is None else rules
    if encoding_of(rules) == "two-chain":
        return _differential_two_chain(samples, seed, max_view, rules)
    rng = random.Random(seed)
    agreed = {"safe_node": 0, "lock_update": 0, "commit_rule": 0, "is_fresh_vote": 0, "quorum_size": 0}
    for _ in range(samples):
        blocks, index, parent = _sampled_tree(rng, max_view)

        def value(expr):
            return z3.simplify(expr)

        block = rng.choice(blocks[1:])
        locked = rng.choice(blocks)
        b = index[block.id]
        expected = rules.safe_node(block, block.justify, locked)
        got = z3.is_true(value(z3_safe_node(z3_extends(parent, b, z3.IntVal(index[locked.id])),
                                            z3.IntVal(block.justify.view), z3.IntVal(locked.view))))
        assert got == expected, f"safe_node disagrees on block v{block.view}, lock v{locked.view}"
        agreed["safe_node"] += 1

        qc = QC(block.view, block, (0, 1, 2))
        new_lock = rules.lock_update(locked, qc)
        one = qc.block
        two_view = one.justify.block.view if one.justify is not None else 0
        got_view = value(z3_lock_after(z3.IntVal(locked.view), z3.IntVal(two_view))).as_long()
        assert got_view == new_lock.view, f"lock_update disagrees: spec v{new_lock.view}, smt v{got_view}"
        agreed["lock_update"] += 1

        target = rules.commit_rule(qc)
        b1_block = block.parent
        b0_block = b1_block.parent if b1_block is not GENESIS else None
        if b0_block is None:
            smt_target = None
        else:
            commits = z3.is_true(value(z3_commits(z3.IntVal(index[block.parent.id]), z3.IntVal(index[b1_block.id]),
                                                  z3.IntVal(index[b1_block.parent.id]), z3.IntVal(index[b0_block.id]),
                                                  z3.IntVal(block.view), z3.IntVal(b1_block.view), z3.IntVal(b0_block.view))))
            smt_target = b0_block if commits else None
        assert smt_target == target, f"commit_rule disagrees on the chain ending at v{block.view}"
        agreed["commit_rule"] += 1

        view, last = rng.randint(0, 8), rng.randint(0, 8)
        assert z3.is_true(value(z3_fresh_vote(z3.IntVal(view), z3.IntVal(last)))) == rules.is_fresh_vote(view, last)
        agreed["is_fresh_vote"] += 1
        f = rng.randint(0, 5)
        n = 3 * f + 1 + rng.randint(0, 3)
        assert rules.quorum_size(n, f) == n - f  # the encoding's certified(b) uses n - f votes
        agreed["quorum_size"] += 1
    return agreed


def _sampled_tree(rng, max_view: int, chain_bias: float = 0.0):
    """A random valid block tree (genesis first; each block justified by a QC for its parent), its
    index of block ids and the z3 parent array of its indices. With `chain_bias`, a block extends
    the latest one with that probability (long chains, so two-chains occur), else a random one."""
    from hotstuff_spec import GENESIS, GENESIS_QC, QC, Block

    blocks = [GENESIS]
    for view in sorted(rng.sample(range(1, max_view + 1), rng.randint(1, max_view))):
        parent = blocks[-1] if chain_bias and rng.random() < chain_bias else rng.choice(blocks)
        justify = GENESIS_QC if parent is GENESIS else QC(parent.view, parent, (0, 1, 2))
        blocks.append(Block(parent=parent, view=view, commands=(), justify=justify, proposer=0))
    index = {b.id: i for i, b in enumerate(blocks)}
    parent = z3.K(z3.IntSort(), z3.IntVal(0))
    for i, b in enumerate(blocks[1:], 1):
        parent = z3.Store(parent, i, index[b.parent.id])
    return blocks, index, parent


def _differential_two_chain(samples: int, seed: int, max_view: int, rules) -> dict[str, int]:
    """differential_check against the two-chain encoding of prove_two_chain_safety."""
    import random

    from hotstuff_spec import QC, TC

    rng = random.Random(seed)
    agreed = {"safe_node": 0, "lock_update": 0, "commit_rule": 0, "safe_to_vote": 0, "is_fresh_vote": 0, "quorum_size": 0}
    for _ in range(samples):
        blocks, index, parent = _sampled_tree(rng, max_view, chain_bias=0.5)
        block, locked = rng.choice(blocks[1:]), rng.choice(blocks)
        assert rules.safe_node(block, block.justify, locked), \
            f"safe_node refuses block v{block.view} with lock v{locked.view}; the two-chain encoding compares no lock"
        agreed["safe_node"] += 1

        qc = QC(block.view, block, (0, 1, 2))
        new_lock = rules.lock_update(locked, qc)
        got_view = z3.simplify(z3.If(z3.IntVal(qc.view) > locked.view, z3.IntVal(qc.view), z3.IntVal(locked.view))).as_long()
        assert got_view == new_lock.view, f"lock_update disagrees: spec v{new_lock.view}, smt v{got_view} (one-chain lock)"
        agreed["lock_update"] += 1

        target = rules.commit_rule(qc)
        b1 = block.parent
        smt_target = None
        if b1.justify is not None:
            commits = z3.is_true(z3.simplify(z3_commits_two_chain(z3.IntVal(index[block.parent.id]), z3.IntVal(index[b1.id]),
                                                                  z3.IntVal(block.view), z3.IntVal(b1.view))))
            smt_target = b1 if commits else None
        assert smt_target == target, f"commit_rule disagrees on the chain ending at v{block.view}"
        agreed["commit_rule"] += 1

        tc = None
        if rng.random() < 0.7:
            tc_view = block.view if rng.random() < 0.8 else rng.randint(1, max_view + 1)
            tc = TC(tc_view, (0, 1, 2), tuple(rng.randint(0, max(tc_view - 1, 0)) for _ in range(3)))
        expected = rules.safe_to_vote(block, tc)
        got = z3.is_true(z3.simplify(z3_safe_to_vote(z3.IntVal(block.view), z3.IntVal(block.justify.view), z3.BoolVal(tc is not None),
                                                     z3.IntVal(tc.view if tc else 0), z3.IntVal(tc.highest_qc_view if tc else 0))))
        assert got == expected, f"safe_to_vote disagrees on block v{block.view} (justify v{block.justify.view}) with {tc}"
        agreed["safe_to_vote"] += 1

        view, last = rng.randint(0, 8), rng.randint(0, 8)
        assert z3.is_true(z3.simplify(z3_fresh_vote(z3.IntVal(view), z3.IntVal(last)))) == rules.is_fresh_vote(view, last)
        agreed["is_fresh_vote"] += 1
        f = rng.randint(0, 5)
        n = 3 * f + 1 + rng.randint(0, 3)
        assert rules.quorum_size(n, f) == n - f
        agreed["quorum_size"] += 1
    return agreed
