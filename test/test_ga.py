"""
Unit tests of :mod:`mjopd_ros.core.ga`, the paper's genetic algorithm (Section IV).

Operators are checked one by one (roulette-wheel probabilities ``1 / cost``,
intermediate recombination with ``u ~ U(-0.25, 1.25)``, Gaussian mutation with
clipping, elitism) and through :class:`~mjopd_ros.core.ga.GeneticSolver` with a
seeded generator over many draws; a crafted population is installed with
:meth:`~mjopd_ros.core.ga.GeneticSolver.restore`.
"""

from dataclasses import replace
import json
import math

from mjopd_ros.core import ga, objective, rollout
from mjopd_ros.core.gains import preset
from mjopd_ros.robots.models import paper_robot, paper_task
import numpy as np
import pytest

A = [0.4, 0.4]
B = [0.6, 0.6]


def _quadratic(x):
    """Return a smooth cost with its minimum at Kp = 3000, Kd = 200."""
    x = np.asarray(x)
    return ((x[:, 0] - 3000.0) / 1e4) ** 2 + ((x[:, 1] - 200.0) / 1e3) ** 2 + 0.01


def _crafted(population, seed, **options):
    """Return a solver after generation 1 whose population alternates genes A and B."""
    solver = ga.GeneticSolver(None, population=population, generations=3, **options)
    genes = [A if i % 2 == 0 else B for i in range(population)]
    solver.restore({'generation': 1, 'genes': genes, 'costs': [1.0] * population,
                    'nfev': population, 'history': [1.0], 'mean_history': [1.0],
                    'best_x_history': [[4000.0, 400.0]],
                    'rng': np.random.default_rng(seed).bit_generator.state})
    return solver


def _children_genes(solver):
    """Return the gene-space children of the next ask()."""
    low, high = solver.bounds[:, 0], solver.bounds[:, 1]
    return (solver.ask() - low) / (high - low)


def test_selection_probabilities_expected_values():
    """Check fitness 1/cost normalized: costs 1, 2, 4, inf give 4/7, 2/7, 1/7, 0."""
    p = ga.selection_probabilities([1.0, 2.0, 4.0, math.inf])
    np.testing.assert_allclose(p, [4 / 7, 2 / 7, 1 / 7, 0.0], rtol=1e-15)
    np.testing.assert_allclose(ga.selection_probabilities([7.0, 14.0, 28.0, math.inf]), p,
                               rtol=1e-15)
    np.testing.assert_allclose(ga.selection_probabilities([3.0, math.nan, 3.0]),
                               [0.5, 0.0, 0.5])


def test_selection_probabilities_degenerate_cases():
    """Check uniform when no cost is finite and all mass on zero costs."""
    np.testing.assert_array_equal(ga.selection_probabilities([math.inf] * 4), [0.25] * 4)
    np.testing.assert_array_equal(ga.selection_probabilities([math.nan, math.inf]),
                                  [0.5, 0.5])
    np.testing.assert_array_equal(ga.selection_probabilities([0.0, 1.0, 0.0, math.inf]),
                                  [0.5, 0.0, 0.5, 0.0])


def test_roulette_index_boundaries():
    """Check the wheel maps r in [0, 1) onto consecutive slices of the probabilities."""
    p = [0.25, 0.5, 0.25]
    assert [ga.roulette_index(p, r) for r in (0.0, 0.2499, 0.25, 0.7499, 0.75, 0.999999)] \
        == [0, 0, 1, 1, 2, 2]
    for zeros_at in ([0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.0]):
        picked = {ga.roulette_index(zeros_at, r) for r in np.linspace(0.0, 0.999999, 1001)}
        assert zeros_at.index(0.0) not in picked


def test_roulette_frequencies_match_probabilities():
    """Check the frequencies of many seeded draws match the probabilities."""
    p = ga.selection_probabilities([1.0, 2.0, 4.0, math.inf, 0.5])
    rng = np.random.default_rng(0)
    counts = np.bincount([ga.roulette_index(p, r) for r in rng.random(50000)], minlength=5)
    np.testing.assert_allclose(counts / 50000, p, atol=0.01)
    assert counts[3] == 0


def test_recombine_and_mutate_operators():
    """Check the recombination formula and mutation with clipping to [0, 1]."""
    p1, p2 = np.array([0.2, 0.8]), np.array([0.6, 0.4])
    np.testing.assert_allclose(ga.recombine(p1, p2, np.array([-0.25, 1.25])), [0.1, 0.3])
    np.testing.assert_allclose(ga.recombine(p1, p2, np.array([0.0, 1.0])), [0.2, 0.4])
    np.testing.assert_array_equal(
        ga.mutate(np.array([0.95, 0.05, 0.5]), np.array([True, True, False]),
                  np.array([0.2, -0.2, 0.3])), [1.0, 0.0, 0.5])


def test_recombination_range_in_solver():
    """Check every child gene lies in p1 + [-0.25, 1.25] (p2 - p1), u uniform per gene."""
    solver = _crafted(2001, 1, crossover_probability=1.0, mutation_probability=0.0)
    children = _children_genes(solver)
    assert children.shape == (2000, 2)
    # Parents are 0.4 or 0.6 per gene: the children stay in [0.35, 0.65] ...
    assert np.all(children >= 0.35 - 1e-12) and np.all(children <= 0.65 + 1e-12)
    # ... and use the whole range, beyond the parents on both sides.
    assert children.min() < 0.36 and children.max() > 0.64
    mixed = ~np.isclose(children, 0.4, atol=1e-12) & ~np.isclose(children, 0.6, atol=1e-12)
    u = (children[mixed] - 0.4) / 0.2  # u or 1 - u: both are U(-0.25, 1.25).
    assert np.mean(u < 0.0) == pytest.approx(1 / 6, abs=0.03)
    assert np.mean(u > 1.0) == pytest.approx(1 / 6, abs=0.03)
    assert np.mean(u) == pytest.approx(0.5, abs=0.03)
    # One u per gene: with different parents, the two genes are blended differently.
    both = mixed.all(axis=1)
    assert np.mean(~np.isclose(children[both, 0], children[both, 1])) > 0.5


def test_no_crossover_copies_first_parent():
    """Check pc = 0 and pm = 0 make every child an exact copy of a parent."""
    children = _children_genes(_crafted(201, 2, crossover_probability=0.0,
                                        mutation_probability=0.0))
    is_a = np.all(np.isclose(children, A, rtol=0, atol=1e-12), axis=1)
    is_b = np.all(np.isclose(children, B, rtol=0, atol=1e-12), axis=1)
    assert np.all(is_a | is_b) and is_a.any() and is_b.any()


def test_mutation_rate_and_clipping():
    """Check pm is per gene and mutated genes are clipped to [0, 1] (the box)."""
    children = _children_genes(_crafted(4001, 3, crossover_probability=0.0,
                                        mutation_probability=0.1))
    changed = ~(np.isclose(children, 0.4) | np.isclose(children, 0.6))
    assert np.mean(changed) == pytest.approx(0.1, abs=0.015)
    wild = _crafted(2001, 4, crossover_probability=0.0, mutation_probability=1.0, sigma=10.0)
    box = wild.ask()
    assert np.all(box >= 0.0) and np.all(box[:, 0] <= 1e4) and np.all(box[:, 1] <= 1e3)
    genes = _children_genes(wild)
    assert np.mean(genes == 0.0) > 0.4 and np.mean(genes == 1.0) > 0.4


def test_elitism_keeps_best_unevaluated():
    """Check the best survives with its cost, is not re-evaluated, and the best never worsens."""
    rows = []

    def func(x):
        rows.append(len(x))
        return _quadratic(x)

    solver = ga.GeneticSolver(func, population=10, generations=6, rng=5)
    previous = None
    for _ in solver:
        if previous is not None:
            np.testing.assert_array_equal(solver.genes[0], previous[0])
            assert solver.costs[0] == previous[1]
        best = int(np.argmin(solver.costs))
        previous = (solver.genes[best].copy(), solver.costs[best])
    assert rows == [10, 9, 9, 9, 9, 9]
    result = solver.result()
    assert result.nfev == sum(rows) == 55 and result.nit == 6
    assert all(b <= a for a, b in zip(result.history, result.history[1:]))
    assert result.fun == min(result.history) == result.history[-1]
    assert len(result.best_x_history) == 6 and len(result.mean_history) == 6


def test_without_elitism_whole_population_evaluated():
    """Check elitism=False evaluates the full population every generation."""
    rows = []

    def func(x):
        rows.append(len(x))
        return _quadratic(x)

    result = ga.GeneticSolver(func, population=6, generations=4, elitism=False,
                              rng=1).solve()
    assert rows == [6, 6, 6, 6] and result.nfev == 24


def test_ga_improves_a_smooth_cost():
    """Check the paper's settings get close to the minimum of a smooth cost."""
    result = ga.minimize(_quadratic, rng=0)
    assert result.success and result.message == 'completed 15 generations'
    assert result.fun < result.history[0]
    assert result.fun < 0.01 + 0.002
    assert np.all(result.x >= [0.0, 0.0]) and np.all(result.x <= [1e4, 1e3])
    np.testing.assert_array_equal(result.gains, result.x)
    assert result.evaluations == result.nfev == 20 + 14 * 19


def test_same_seed_same_gains_different_seed_different_gains():
    """Check a seed fixes the result and another seed changes it."""
    first = ga.minimize(_quadratic, population=8, generations=5, rng=42)
    second = ga.minimize(_quadratic, population=8, generations=5,
                         rng=np.random.default_rng(42))
    other = ga.minimize(_quadratic, population=8, generations=5, rng=43)
    np.testing.assert_array_equal(first.x, second.x)
    assert first.history == second.history
    assert not np.array_equal(first.x, other.x)


def test_ask_tell_equals_next():
    """Check driving with ask/tell gives the same result as __next__ and solve()."""
    by_next = ga.GeneticSolver(_quadratic, population=8, generations=5, rng=9)
    for step in by_next:
        assert len(step) == 2
    by_ask = ga.GeneticSolver(None, population=8, generations=5, rng=9)
    while not by_ask.done:
        candidates = by_ask.ask()
        np.testing.assert_array_equal(by_ask.ask(), candidates)  # ask() is idempotent.
        by_ask.tell(_quadratic(candidates))
    a, b = by_next.result(), by_ask.result()
    np.testing.assert_array_equal(a.x, b.x)
    assert a.history == b.history and a.nfev == b.nfev
    np.testing.assert_array_equal(a.x, ga.GeneticSolver(_quadratic, population=8,
                                                        generations=5, rng=9).solve().x)


@pytest.mark.parametrize('stop_after', [0, 1, 3, 5])
def test_state_restore_mid_run_gives_same_result(stop_after):
    """Check a JSON checkpoint restored into a fresh solver ends as the uninterrupted run."""
    options = {'population': 8, 'generations': 6}
    full = ga.GeneticSolver(_quadratic, rng=11, **options).solve()
    first = ga.GeneticSolver(_quadratic, rng=11, **options)
    for _ in range(stop_after):
        next(first)
    state = json.loads(json.dumps(first.state()))
    resumed = ga.GeneticSolver(_quadratic, rng=999, **options).restore(state)
    result = resumed.solve()
    np.testing.assert_array_equal(result.x, full.x)
    assert result.history == full.history and result.nfev == full.nfev
    assert result.best_x_history == full.best_x_history


def test_diverged_rollout_gets_zero_probability():
    """Check a diverged rollout's cost (inf) gets zero selection probability."""
    reference = rollout.simulate(paper_task(), *preset('zn-pd-paper'))
    unlimited = rollout.Task(robot=replace(paper_robot(), torque_limits=(1e9, 1e9)))
    diverged = rollout.simulate(unlimited, (1e4, 1e4), (1e3, 1e3))
    assert diverged.diverged
    obj = objective.Objective.from_reference_record(reference)
    costs = [obj.evaluate(r, 1).cost for r in (reference, diverged, reference)]
    p = ga.selection_probabilities(costs)
    assert p[1] == 0.0 and p[0] == pytest.approx(0.5)


def test_infinite_and_nan_costs_never_become_parents():
    """Check with pc = pm = 0 every child copies a candidate with a finite cost."""
    def func(x):
        costs = _quadratic(x)
        costs[x[:, 0] > 5000.0] = math.inf
        costs[x[:, 1] > 800.0] = math.nan
        return costs

    solver = ga.GeneticSolver(func, population=30, generations=2, crossover_probability=0.0,
                              mutation_probability=0.0, rng=3)
    first = solver.ask()
    solver.tell(func(first))
    assert np.isinf(solver.costs).sum() > 5  # NaN counted as inf.
    finite = first[np.isfinite(func(first))]
    for child in solver.ask():
        assert np.any(np.all(np.isclose(finite, child, rtol=1e-12), axis=1))


def test_all_candidates_diverged():
    """Check a run where everything diverges ends unsuccessful with a clear message."""
    result = ga.minimize(lambda x: np.full(len(x), math.inf), population=4, generations=3,
                         rng=0)
    assert not result.success and result.fun == math.inf
    assert result.message == 'every candidate diverged or failed'
    assert all(math.isnan(m) for m in result.mean_history)


def test_result_before_and_during_run():
    """Check result() before any generation and after part of the run."""
    solver = ga.GeneticSolver(_quadratic, population=4, generations=3, rng=0)
    empty = solver.result()
    assert empty.message == 'no generation evaluated' and empty.fun == math.inf
    assert np.all(np.isnan(empty.x)) and not empty.success
    next(solver)
    partial = solver.result()
    assert partial.message == 'stopped after 1 of 3 generations' and not partial.success


def test_ask_tell_misuse_raises():
    """Check tell without ask, wrong cost counts, checkpoints mid-step and asking when done."""
    solver = ga.GeneticSolver(None, population=4, generations=2, rng=0)
    with pytest.raises(RuntimeError, match=r'tell\(\) called without ask\(\)'):
        solver.tell([1.0] * 4)
    with pytest.raises(RuntimeError, match=r'no func given: drive the solver with ask\(\)'):
        next(solver)
    solver.ask()
    with pytest.raises(RuntimeError, match=r'cannot checkpoint between ask\(\) and tell\(\)'):
        solver.state()
    with pytest.raises(ValueError, match=r'expected 4 costs, got 3'):
        solver.tell([1.0] * 3)
    solver.tell([1.0, 2.0, 3.0, 4.0])
    assert len(solver.ask()) == 3
    solver.tell([1.0, 2.0, 3.0])
    with pytest.raises(StopIteration, match=r'all generations are done'):
        solver.ask()


@pytest.mark.parametrize('options, match', [
    ({'population': 1}, r'population must be an integer >= 2, got 1'),
    ({'population': 2.5}, r'population must be an integer >= 2, got 2\.5'),
    ({'population': True}, r'population must be an integer >= 2, got True'),
    ({'population': math.inf}, r'population must be an integer >= 2, got inf'),
    ({'generations': 0}, r'generations must be an integer >= 1, got 0'),
    ({'generations': math.nan}, r'generations must be an integer >= 1, got nan'),
    ({'crossover_probability': 1.5}, r'crossover_probability must be in \[0, 1\], got 1\.5'),
    ({'mutation_probability': -0.1}, r'mutation_probability must be in \[0, 1\], got -0\.1'),
    ({'mutation_probability': math.nan}, r'mutation_probability must be in \[0, 1\], got nan'),
    ({'sigma': -1.0}, r'sigma must be finite and >= 0, got -1\.0'),
    ({'sigma': math.inf}, r'sigma must be finite and >= 0, got inf'),
    ({'bounds': ((0.0, 1.0, 2.0),)}, r'bounds must be a sequence of \(low, high\) pairs, '
                                     r'got shape \(1, 3\)'),
    ({'bounds': ((0.0, 1e4), (5.0, 5.0))}, r'each bound needs finite low < high, got '
                                           r'\[\[0\.0, 10000\.0\], \[5\.0, 5\.0\]\]'),
    ({'bounds': ((0.0, math.inf),)}, r'each bound needs finite low < high'),
])
def test_invalid_options_raise_naming_the_problem(options, match):
    """Check each invalid option raises ValueError saying what is wrong."""
    with pytest.raises(ValueError, match=match):
        ga.GeneticSolver(_quadratic, **options)
