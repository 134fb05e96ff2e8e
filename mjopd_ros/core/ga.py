"""
The paper's genetic algorithm (Section IV), one generation per step.

Shaped like scipy's ``differential_evolution``: a solver object that advances
one generation per :meth:`GeneticSolver.__next__` (or, for asynchronous
drivers such as the tuner node, per :meth:`~GeneticSolver.ask` /
:meth:`~GeneticSolver.tell` pair), a seeded :class:`numpy.random.Generator`,
and a :class:`GAResult`.

Operators, in gene space [0, 1]^d scaled linearly to the search box:

* generation 1 is ``population`` uniform random individuals;
* roulette-wheel selection with fitness ``1 / cost`` (scale-invariant: the
  probabilities do not change when every cost is multiplied by a constant);
  a diverged or failed candidate (``cost = inf``) has probability zero; if no
  candidate has a finite cost, selection is uniform;
* intermediate recombination with probability ``pc``:
  ``child = p1 + u (p2 - p1)``, ``u ~ U(-0.25, 1.25)`` per gene (else the
  child is a copy of ``p1``);
* Gaussian mutation, ``sigma`` = 0.1 in gene space, each gene with
  probability ``pm``; then clipping to [0, 1];
* elitism: the best individual survives into the next generation unevaluated.

The random numbers are drawn in a fixed order per child (parent 1, parent 2,
crossover draw, u, mutation mask, noise), all of them every time, so a seed
gives the same gains whatever the costs' evaluation order or timing.
"""

from dataclasses import dataclass, field

import numpy as np

BLEND = 0.25


@dataclass
class GAResult:
    """
    The outcome of a GA run (scipy ``OptimizeResult`` names where they exist).

    Attributes
    ----------
    x : numpy.ndarray
        Best gains found (in the search box).
    fun : float
        Their cost.
    history : list of float
        Best cost of each generation.
    mean_history : list of float
        Mean finite cost of each generation (NaN when none is finite).
    nfev : int
        Number of cost evaluations.
    nit : int
        Number of generations completed.
    success : bool
        True when every generation ran and a finite cost was found.
    message : str
        What happened.

    """

    x: np.ndarray
    fun: float
    history: list = field(default_factory=list)
    mean_history: list = field(default_factory=list)
    best_x_history: list = field(default_factory=list)
    nfev: int = 0
    nit: int = 0
    success: bool = False
    message: str = ''

    @property
    def gains(self):
        """Return ``x``, the tuned (Kp, Kd)."""
        return self.x

    @property
    def evaluations(self):
        """Return ``nfev``."""
        return self.nfev


def _is_count(value, minimum):
    """Return True for an integer-valued number >= minimum (not bool, NaN or inf)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer)):
        return False
    return bool(np.isfinite(value)) and int(value) == value and value >= minimum


def _check_probability(value, name):
    if not (0.0 <= value <= 1.0):
        raise ValueError(f'{name} must be in [0, 1], got {value}')
    return float(value)


def selection_probabilities(costs):
    """
    Return the roulette-wheel probabilities for ``costs`` (fitness 1 / cost).

    Non-finite costs get zero; a zero cost gets all the probability mass
    (shared among the zeros); when no cost is finite, uniform.
    """
    costs = np.asarray(costs, dtype=float)
    finite = np.isfinite(costs)
    if not finite.any():
        return np.full(costs.size, 1.0 / costs.size)
    zeros = finite & (costs <= 0.0)
    if zeros.any():
        return zeros / zeros.sum()
    fitness = np.where(finite, 1.0 / np.where(finite, costs, 1.0), 0.0)
    return fitness / fitness.sum()


def roulette_index(probabilities, r):
    """Return the index picked by a uniform draw ``r`` in [0, 1) on the wheel."""
    cumulative = np.cumsum(probabilities)
    idx = int(np.searchsorted(cumulative, r * cumulative[-1], side='right'))
    return min(idx, len(probabilities) - 1)


def recombine(p1, p2, u):
    """Return the intermediate recombination ``p1 + u (p2 - p1)``."""
    return p1 + u * (p2 - p1)


def mutate(genes, mask, noise):
    """Add ``noise`` where ``mask`` is true and clip to [0, 1]."""
    return np.clip(genes + np.where(mask, noise, 0.0), 0.0, 1.0)


class GeneticSolver:
    """
    Minimize a cost over a box with the paper's GA.

    Parameters
    ----------
    func : callable or None
        ``func(x) -> costs`` for ``x`` of shape (m, d) in the box, returning m
        costs (``inf`` for a diverged candidate). Needed for ``__next__`` and
        :meth:`solve`; leave None to drive the solver with ask/tell.
    bounds : sequence of (low, high)
        The search box per gene, default the paper's ``0 < Kp < 1e4``,
        ``0 < Kd < 1e3``.
    population : int
        M, at least 2.
    generations : int
        Number of generations, generation 1 being the random population.
    crossover_probability, mutation_probability : float
        pc and pm (pm per gene).
    sigma : float
        Standard deviation of the Gaussian mutation in gene space.
    elitism : bool
        Keep the best individual unevaluated.
    rng : int, numpy.random.Generator or None
        Seed or generator.
    initial : sequence of float or None
        A point of the box put into the first population in place of its first
        random individual (the random draws are the same; clipped to the box).

    """

    def __init__(self, func=None, bounds=((0.0, 1e4), (0.0, 1e3)), *, population=20,
                 generations=15, crossover_probability=0.8, mutation_probability=0.1,
                 sigma=0.1, elitism=True, rng=None, initial=None):
        bounds = np.asarray(bounds, dtype=float)
        if bounds.ndim != 2 or bounds.shape[1] != 2:
            raise ValueError(f'bounds must be a sequence of (low, high) pairs, got shape '
                             f'{bounds.shape}')
        if not np.all(np.isfinite(bounds)) or np.any(bounds[:, 1] <= bounds[:, 0]):
            raise ValueError(f'each bound needs finite low < high, got {bounds.tolist()}')
        if not _is_count(population, 2):
            raise ValueError(f'population must be an integer >= 2, got {population}')
        if not _is_count(generations, 1):
            raise ValueError(f'generations must be an integer >= 1, got {generations}')
        if not (np.isfinite(sigma) and sigma >= 0):
            raise ValueError(f'sigma must be finite and >= 0, got {sigma}')
        self.func = func
        self.bounds = bounds
        self.population_size = int(population)
        self.generations = int(generations)
        self.pc = _check_probability(crossover_probability, 'crossover_probability')
        self.pm = _check_probability(mutation_probability, 'mutation_probability')
        self.sigma = float(sigma)
        self.elitism = bool(elitism)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.initial = None
        if initial is not None:
            initial = np.asarray(initial, dtype=float)
            if initial.shape != (bounds.shape[0],) or not np.all(np.isfinite(initial)):
                raise ValueError(f'initial needs {bounds.shape[0]} finite values, got '
                                 f'{initial.tolist()}')
            low, high = bounds[:, 0], bounds[:, 1]
            self.initial = np.clip((initial - low) / (high - low), 0.0, 1.0)
        self.generation = 0
        self.genes = None
        self.costs = None
        self.nfev = 0
        self.history = []
        self.mean_history = []
        self.best_x_history = []
        self._pending = None

    # -- gene space ---------------------------------------------------------------------------
    def to_box(self, genes):
        """Scale genes in [0, 1] to the search box."""
        low, high = self.bounds[:, 0], self.bounds[:, 1]
        return low + np.asarray(genes, dtype=float) * (high - low)

    @property
    def done(self):
        """Return True when every generation has been evaluated."""
        return self.generation >= self.generations

    # -- ask / tell ---------------------------------------------------------------------------
    def ask(self):
        """
        Return the candidates of the next generation to evaluate, shape (m, d).

        Generation 1 returns the whole random population; later generations
        return the children only (the elite keeps its cost). Calling ask twice
        without tell returns the same candidates.
        """
        if self.done:
            raise StopIteration('all generations are done')
        if self._pending is not None:
            return self.to_box(self._pending[0])
        d = self.bounds.shape[0]
        if self.generation == 0:
            children = self.rng.random((self.population_size, d))
            if self.initial is not None:  # The same draws, the first replaced.
                children[0] = self.initial
            elite = None
        else:
            n_children = self.population_size - (1 if self.elitism else 0)
            probabilities = selection_probabilities(self.costs)
            children = np.empty((n_children, d))
            for i in range(n_children):
                r1, r2, rc = self.rng.random(3)
                u = self.rng.uniform(-BLEND, 1.0 + BLEND, d)
                mask = self.rng.random(d) < self.pm
                noise = self.rng.normal(0.0, self.sigma, d)
                p1 = self.genes[roulette_index(probabilities, r1)]
                p2 = self.genes[roulette_index(probabilities, r2)]
                child = recombine(p1, p2, u) if rc < self.pc else p1.copy()
                children[i] = mutate(child, mask, noise)
            elite = None
            if self.elitism:
                best = int(np.argmin(self.costs))
                elite = (self.genes[best].copy(), float(self.costs[best]))
        self._pending = (children, elite)
        return self.to_box(children)

    def tell(self, costs):
        """
        Give the costs of the candidates from :meth:`ask` (same order) and advance.

        Returns
        -------
        tuple
            ``(best_x, best_cost)`` of the generation just completed.

        """
        if self._pending is None:
            raise RuntimeError('tell() called without ask()')
        children, elite = self._pending
        costs = np.asarray(costs, dtype=float).reshape(-1)
        if costs.size != children.shape[0]:
            raise ValueError(f'expected {children.shape[0]} costs, got {costs.size}')
        costs = np.where(np.isnan(costs), np.inf, costs)
        self.nfev += costs.size
        if elite is not None:
            self.genes = np.vstack([elite[0][None, :], children])
            self.costs = np.concatenate([[elite[1]], costs])
        else:
            self.genes = children
            self.costs = costs
        self._pending = None
        self.generation += 1
        best = int(np.argmin(self.costs))
        finite = self.costs[np.isfinite(self.costs)]
        self.history.append(float(self.costs[best]))
        self.mean_history.append(float(finite.mean()) if finite.size else float('nan'))
        self.best_x_history.append(self.to_box(self.genes[best]).tolist())
        return self.to_box(self.genes[best]), float(self.costs[best])

    # -- iteration ----------------------------------------------------------------------------
    def __iter__(self):
        """Iterate over generations."""
        return self

    def __next__(self):
        """Evaluate one generation with ``func``; return ``(best_x, best_cost)``."""
        if self.done:
            raise StopIteration
        if self.func is None:
            raise RuntimeError('no func given: drive the solver with ask() and tell()')
        candidates = self.ask()
        return self.tell(self.func(candidates))

    def solve(self):
        """Run every remaining generation and return the :class:`GAResult`."""
        for _ in self:
            pass
        return self.result()

    def result(self):
        """Return the :class:`GAResult` of the generations run so far."""
        if self.costs is None:
            return GAResult(x=np.full(self.bounds.shape[0], np.nan), fun=float('inf'),
                            message='no generation evaluated')
        best = int(np.argmin(self.costs))
        fun = float(self.costs[best])
        success = self.done and np.isfinite(fun)
        if not np.isfinite(fun):
            message = 'every candidate diverged or failed'
        elif self.done:
            message = f'completed {self.generation} generations'
        else:
            message = f'stopped after {self.generation} of {self.generations} generations'
        return GAResult(x=self.to_box(self.genes[best]), fun=fun, history=list(self.history),
                        mean_history=list(self.mean_history),
                        best_x_history=list(self.best_x_history), nfev=self.nfev,
                        nit=self.generation, success=bool(success), message=message)

    # -- checkpoints --------------------------------------------------------------------------
    def state(self):
        """Return a JSON-serializable checkpoint of the solver between generations."""
        if self._pending is not None:
            raise RuntimeError('cannot checkpoint between ask() and tell()')
        return {
            'generation': self.generation,
            'genes': None if self.genes is None else self.genes.tolist(),
            'costs': None if self.costs is None else [float(c) for c in self.costs],
            'nfev': self.nfev,
            'history': list(self.history),
            'mean_history': list(self.mean_history),
            'best_x_history': list(self.best_x_history),
            'rng': self.rng.bit_generator.state,
        }

    def restore(self, state):
        """Continue from a checkpoint made by :meth:`state` with the same settings."""
        self.generation = int(state['generation'])
        self.genes = None if state['genes'] is None else np.asarray(state['genes'], float)
        self.costs = None if state['costs'] is None else np.asarray(state['costs'], float)
        self.nfev = int(state['nfev'])
        self.history = list(state['history'])
        self.mean_history = list(state['mean_history'])
        self.best_x_history = list(state['best_x_history'])
        self.rng.bit_generator.state = state['rng']
        self._pending = None
        return self


def minimize(func, bounds=((0.0, 1e4), (0.0, 1e3)), **options):
    """Run :class:`GeneticSolver` to completion and return its :class:`GAResult`."""
    return GeneticSolver(func, bounds, **options).solve()
