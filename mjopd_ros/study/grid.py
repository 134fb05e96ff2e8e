"""
The study's grid over the paper's open choices, and the validation of its lists.

A *reading* of the paper is one control period (with its RK4 substeps), one
kind of search interval (``fixed``: the Eq. 15 box; ``zn``: multiples of the
paper's ZN-PD gains, :func:`mjopd_ros.core.bounds.zn_bounds`) and one
normalization of Eq. 14 (``reference`` or ``none``), on a plant with ``ideal`` or
``typical`` sensing (docs/design.md section 7, :func:`mjopd_ros.core.sensing.preset`; default
``ideal`` only, the paper's plant). Each reading is tuned with several GA seeds.

Substeps: the fewest that keep the RK4 step ``dt / substeps`` at or below
:data:`MAX_RK4_STEP` (0.25 ms): 4 at 1 ms, 2 at 0.5 ms, 1 at 0.2 ms and 0.1 ms.

Limits (so that no input can hang the machine or exhaust its memory): at most
:data:`MAX_SEEDS` seeds, :data:`MAX_PERIODS` control periods in
[:data:`MIN_PERIOD`, :data:`MAX_PERIOD`] s, :data:`MAX_SAMPLES` samples per
rollout and :data:`MAX_WORK` rollout samples for the whole grid (the
default grid needs about 4.1e8).
"""

from dataclasses import dataclass
import math

from mjopd_ros.core.objective import NORMALIZATIONS
from mjopd_ros.core.sensing import PRESETS as SENSING  # noqa: F401 - the axis choices

MAX_RK4_STEP = 0.25e-3
"""Largest RK4 step (s) the chosen substeps allow."""
DEFAULT_PERIODS = (0.001, 0.0005, 0.0002, 0.0001)
DEFAULT_BOUNDS = ('fixed', 'zn')
"""The search intervals the study reads: the paper's box and multiples of its ZN gains (the
margin region, ``margins``, is a URDF robot's: the paper's arm has no constraint)."""
DEFAULT_NORMALIZATIONS = NORMALIZATIONS
DEFAULT_SEEDS = (0, 1, 2, 3, 4)
DEFAULT_SENSING = ('ideal',)
"""The sensing axis of the default grid: the paper's ideal plant only (its output stays
what it was before the axis existed)."""
MAX_SEEDS = 20
MAX_SEED = 2 ** 32 - 1
MAX_PERIODS = 8
MIN_PERIOD = 1e-5
MAX_PERIOD = 0.01
MAX_SUBSTEPS = 1000
MAX_SAMPLES = 200_001
MAX_WORK = 2.0e9
GA_ROLLOUTS = 573
"""Rollouts of one paper GA run: the reference, then 2 joints x (20 + 14 x 19)."""


@dataclass(frozen=True)
class Reading:
    """
    One reading of the paper's open choices.

    Attributes
    ----------
    control_period : float
        dt (s).
    substeps : int
        RK4 steps per control period.
    bounds : str
        'fixed' or 'zn'.
    normalization : str
        'reference' or 'none'.
    sensing : str
        The sensing preset of the plant: 'ideal' (default) or 'typical'.

    """

    control_period: float
    substeps: int
    bounds: str
    normalization: str
    sensing: str = 'ideal'

    @property
    def label(self):
        """Return a short label, e.g. ``1 ms/fixed/reference`` (``.../typical`` if sensed)."""
        text = f'{self.control_period * 1e3:g} ms/{self.bounds}/{self.normalization}'
        return text if self.sensing == 'ideal' else f'{text}/{self.sensing}'


def substeps_for(control_period, max_step=MAX_RK4_STEP):
    """Return the fewest substeps keeping ``control_period / substeps <= max_step``."""
    n = max(1, math.ceil(control_period / max_step - 1e-9))
    return n


def readings(periods=DEFAULT_PERIODS, bounds=DEFAULT_BOUNDS,
             normalizations=DEFAULT_NORMALIZATIONS, substeps=None, sensing=DEFAULT_SENSING):
    """
    Return the grid's readings: sensing, then control period, bounds and normalization.

    Parameters
    ----------
    periods : sequence of float
        Control periods (s).
    bounds, normalizations : sequence of str
        Kinds of search interval and normalizations.
    substeps : int or None
        RK4 substeps for every period (None: :func:`substeps_for` each).
    sensing : sequence of str
        Sensing presets (:data:`SENSING`).

    """
    return [Reading(float(dt), substeps_for(dt) if substeps is None else int(substeps), b, n,
                    s)
            for s in sensing for dt in periods for b in bounds for n in normalizations]


def _items(text, name):
    if not isinstance(text, str):
        raise ValueError(f'{name} must be a comma-separated list, got {text!r}')
    parts = [p.strip() for p in text.split(',')]
    if not text.strip() or any(not p for p in parts):
        raise ValueError(f'{name} needs a comma-separated list without empty items, '
                         f'got {text!r}')
    if len(set(parts)) != len(parts):
        raise ValueError(f'{name} lists an item twice in {text!r}')
    return parts


def parse_seeds(text):
    """Return the seeds of ``'0,1,2'``: distinct integers in [0, 2**32-1], at most 20."""
    parts = _items(text, 'seeds')
    if len(parts) > MAX_SEEDS:
        raise ValueError(f'seeds: at most {MAX_SEEDS} seeds, got {len(parts)}')
    seeds = []
    for p in parts:
        try:
            value = int(p)
        except ValueError:
            raise ValueError(f'seeds: {p!r} is not an integer') from None
        if not 0 <= value <= MAX_SEED:
            raise ValueError(f'seeds: {value} is outside [0, {MAX_SEED}]')
        seeds.append(value)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f'seeds lists a seed twice in {text!r}')
    return tuple(seeds)


def parse_periods(text):
    """Return the control periods of ``'0.001,0.0005'`` (s), distinct, at most 8."""
    parts = _items(text, 'control periods')
    if len(parts) > MAX_PERIODS:
        raise ValueError(f'control periods: at most {MAX_PERIODS}, got {len(parts)}')
    periods = []
    for p in parts:
        try:
            value = float(p)
        except ValueError:
            raise ValueError(f'control periods: {p!r} is not a number') from None
        if not (math.isfinite(value) and MIN_PERIOD <= value <= MAX_PERIOD):
            raise ValueError(f'control periods: {p} s is outside [{MIN_PERIOD}, '
                             f'{MAX_PERIOD}] s')
        periods.append(value)
    if len(set(periods)) != len(periods):
        raise ValueError(f'control periods lists a period twice in {text!r}')
    return tuple(periods)


def parse_choices(text, name, choices):
    """Return the distinct items of ``text``, each one of ``choices``."""
    parts = _items(text, name)
    for p in parts:
        if p not in choices:
            raise ValueError(f'{name}: unknown {p!r} (known: {",".join(choices)})')
    return tuple(parts)


def check_grid(grid, seeds, duration):
    """
    Refuse a grid too large to run (ValueError naming the limit); return the work.

    Parameters
    ----------
    grid : list of Reading
        The readings.
    seeds : sequence of int
        Seeds per reading.
    duration : float
        Trajectory duration (s).

    Returns
    -------
    float
        Rollout samples of the whole grid.

    """
    work = 0.0
    for r in grid:
        samples = duration / r.control_period + 1
        if samples > MAX_SAMPLES:
            raise ValueError(f'a rollout of {duration:g} s at {r.control_period:g} s has '
                             f'{samples:.0f} samples, more than {MAX_SAMPLES}')
        if r.substeps > MAX_SUBSTEPS:
            raise ValueError(f'substeps: at most {MAX_SUBSTEPS}, got {r.substeps}')
        work += GA_ROLLOUTS * len(seeds) * samples * max(1.0, r.substeps / 4)
    if work > MAX_WORK:
        raise ValueError(f'the grid needs {work:.3g} rollout samples, more than the limit '
                         f'{MAX_WORK:.3g}')
    return work
