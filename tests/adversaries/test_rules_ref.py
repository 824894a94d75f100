"""Rules by name or by "package.module:ATTRIBUTE" reference: resolved by import in whichever process
needs them, with one-line typed errors for what is wrong."""

import multiprocessing
import sys
import textwrap
from concurrent.futures import ProcessPoolExecutor

import pytest

from adversaries.fuzz import FuzzTask, run_batch
from adversaries.mutants import MUTANTS, UnknownRules, resolve_rules
from adversaries.rules_ref import RulesReferenceError
from adversaries.scenario import Scenario
from hotstuff_spec import HOTSTUFF, Rules
from infrastructure.errors import InputError

RULES_MODULE = '''
from dataclasses import replace

from hotstuff_spec import HOTSTUFF


def two_f(n, f):
    return max(2 * f, 1)


TWO_F = replace(HOTSTUFF, name="two-f", quorum_size=two_f)
NOT_RULES = 3


def make_two_f():
    return TWO_F


def needs_an_argument(n):
    return TWO_F
'''


@pytest.fixture
def module_in_cwd(tmp_path, monkeypatch, request):
    """A rules module written to the working directory, under a name no other test imports."""
    name = f"rules_ref_{request.node.name.replace('[', '_').replace(']', '').replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(RULES_MODULE))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))  # the resolver puts the working directory on it
    yield name
    sys.modules.pop(name, None)


def test_names_resolve_to_the_protocol_and_the_mutants():
    assert resolve_rules("hotstuff") is HOTSTUFF
    assert resolve_rules("quorum-2f") is MUTANTS["quorum-2f"].rules


def test_a_reference_resolves_to_a_value_or_what_a_callable_returns(module_in_cwd):
    value = resolve_rules(f"{module_in_cwd}:TWO_F")
    assert isinstance(value, Rules) and value.name == "two-f"
    assert resolve_rules(f"{module_in_cwd}:make_two_f") is value
    assert resolve_rules(f"{module_in_cwd}:make_two_f") is resolve_rules(f"{module_in_cwd}:make_two_f")  # made once


def test_the_examples_resolve_from_the_repository_root(monkeypatch):
    from pathlib import Path

    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    monkeypatch.setattr(sys, "path", list(sys.path))
    assert resolve_rules("examples.equivalent_rules:SAFE_NODE_DE_MORGAN").name == "safe-node-de-morgan"


@pytest.mark.parametrize("attribute, complaint", [
    ("NOPE", "has no attribute 'NOPE'"),
    ("NOT_RULES", "is of type int, not a hotstuff_spec.Rules value"),
    ("needs_an_argument", "needs_an_argument() cannot be called without arguments"),
])
def test_a_reference_to_no_rules_value_is_a_one_line_input_error(module_in_cwd, attribute, complaint):
    with pytest.raises(RulesReferenceError) as raised:
        resolve_rules(f"{module_in_cwd}:{attribute}")
    assert isinstance(raised.value, InputError) and complaint in str(raised.value) and "\n" not in str(raised.value)


@pytest.mark.parametrize("reference, complaint", [
    ("no_such_module_here:X", "cannot import module 'no_such_module_here'"),
    ("json:", "is not of the form package.module:ATTRIBUTE"),
    (".relative:X", "is not of the form package.module:ATTRIBUTE"),
])
def test_a_malformed_or_unimportable_reference_is_an_input_error(reference, complaint):
    with pytest.raises(RulesReferenceError, match=complaint):
        resolve_rules(reference)


def test_an_unknown_name_lists_the_known_ones_and_the_reference_form():
    with pytest.raises(UnknownRules, match="quorum-2f.*package.module:ATTRIBUTE"):
        resolve_rules("no-such-rules")


def test_a_scenario_carries_the_reference_through_json(module_in_cwd):
    scenario = Scenario.make(4, rules=f"{module_in_cwd}:TWO_F")
    rebuilt = Scenario.from_json(scenario.to_json())
    assert rebuilt.rules == f"{module_in_cwd}:TWO_F" and rebuilt.model().rules.name == "two-f"


def test_a_fresh_worker_process_resolves_the_reference_itself(module_in_cwd):
    """Spawned, not forked: the worker starts with an empty resolver and imports from its working directory."""
    task = FuzzTask("walk", f"{module_in_cwd}:TWO_F", 1, 0, 4)
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        [result] = pool.map(run_batch, [task])
    assert result["violation"] is not None and result["violation"]["property"] == "QuorumIntegrity"
