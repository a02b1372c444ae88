"""Scenario trees: probabilities, exactness of most_probable, coverage of full, seeded sampling."""

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from assist.scenario_tree import ScenarioTree
from drivermodel.chain import MarkovChain
from drivermodel.synthetic import PAPER_TRANSITION
from study.cli import main

PAPER = MarkovChain(np.array(PAPER_TRANSITION))


def product_of_entries(q: np.ndarray, root: int, path) -> float:
    p, prev = 1.0, root
    for b in path:
        p *= q[prev, b]
        prev = b
    return p


random_chains = st.integers(2, 4).flatmap(
    lambda n: st.lists(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n), min_size=n, max_size=n)).map(
    lambda rows: MarkovChain(np.array([np.array(r) + 1e-3 for r in rows]) /
                             np.array([[sum(r) + 1e-3 * len(r)] for r in rows])))


@pytest.mark.parametrize("method", ["sampled", "most_probable", "full"])
def test_tree_probabilities_are_products_of_q_entries_from_the_root(method):
    tree = {"sampled": lambda: ScenarioTree.sampled(PAPER, 1, 6, 200, 0.0, np.random.default_rng(1)),
            "most_probable": lambda: ScenarioTree.most_probable(PAPER, 1, 6, 30),
            "full": lambda: ScenarioTree.full(PAPER, 1, 4)}[method]()
    for path, p in zip(tree.bins, tree.probabilities):
        assert p == pytest.approx(product_of_entries(PAPER.transition, 1, path), rel=1e-12)
    assert len({tuple(p) for p in tree.bins}) == tree.size  # distinct paths
    assert tree.weights.sum() == pytest.approx(1.0)
    assert tree.covered_probability == pytest.approx(tree.probabilities.sum())


@given(random_chains, st.integers(0, 3), st.integers(1, 4), st.integers(1, 30))
@settings(max_examples=60, deadline=None)
def test_most_probable_equals_a_brute_force_top_k(chain, root, horizon, k):
    root = root % chain.size
    everything = sorted((product_of_entries(chain.transition, root, path) for path in
                         itertools.product(range(chain.size), repeat=horizon)), reverse=True)
    tree = ScenarioTree.most_probable(chain, root, horizon, k)
    np.testing.assert_allclose(np.sort(tree.probabilities)[::-1], everything[:k], rtol=1e-9)


@given(random_chains, st.integers(0, 3), st.integers(1, 5))
@settings(max_examples=30, deadline=None)
def test_full_tree_covers_probability_one(chain, root, horizon):
    tree = ScenarioTree.full(chain, root % chain.size, horizon)
    assert tree.size == chain.size ** horizon
    assert tree.covered_probability == pytest.approx(1.0, abs=1e-9)


def test_sampled_tree_is_reproducible_with_a_seed_and_keeps_only_likely_distinct_paths():
    a = ScenarioTree.sampled(PAPER, 2, 10, 50, 1e-4, np.random.default_rng(7))
    b = ScenarioTree.sampled(PAPER, 2, 10, 50, 1e-4, np.random.default_rng(7))
    c = ScenarioTree.sampled(PAPER, 2, 10, 50, 1e-4, np.random.default_rng(8))
    np.testing.assert_array_equal(a.bins, b.bins)
    assert not np.array_equal(a.bins, c.bins) or a.size != c.size
    assert np.all(a.probabilities >= 1e-4)
    assert 5 <= a.size <= 50 and 0.05 < a.covered_probability < 0.5


def test_sampled_tree_keeps_the_most_probable_draw_when_none_reaches_the_threshold():
    tree = ScenarioTree.sampled(PAPER, 0, 10, 5, 0.9, np.random.default_rng(0))
    assert tree.size == 1


def test_tree_command_prints_scenarios_as_json(capsys):
    assert main(["tree", "--profile", "paper-scenario-1", "--root", "2", "--horizon", "3", "--method", "full",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "full" and len(doc["scenarios"]) == 125
    assert doc["covered_probability"] == pytest.approx(1.0)
    top = doc["scenarios"][0]
    assert top["bins"] == [2, 2, 2] and top["errors_mps2"] == [0.0, 0.0, 0.0]
    assert top["probability"] == pytest.approx(0.78 ** 3)


def test_tree_command_sampled_is_seeded(capsys):
    args = ["tree", "--profile", "paper-scenario-2", "--root", "0", "--horizon", "10", "--method", "sampled",
            "--seed", "3", "--json"]
    main(args)
    first = json.loads(capsys.readouterr().out)
    main(args)
    assert json.loads(capsys.readouterr().out) == first
    assert first["scenarios"][0]["errors_mps2"][0] in (-0.5, -0.2, 0.0, 0.2, 0.5)


@pytest.mark.parametrize("argv, named", [
    (["--profile", "nope.json", "--root", "0"], "nope.json"),
    (["--profile", "paper-scenario-1", "--root", "7"], "--root"),
    (["--profile", "paper-scenario-1", "--root", "0", "--method", "full", "--horizon", "12"], "--horizon"),
])
def test_tree_command_rejects_bad_input_with_status_2(argv, named, capsys):
    assert main(["tree", *argv]) == 2
    assert named in capsys.readouterr().err
