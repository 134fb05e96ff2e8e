"""
The MJ-OPD objective of Eq. 14, per joint, with its four terms raw and normalized.

Over the samples k = 0..N of a rollout, for joint j::

    E  = sum |q_des - q| dt            (tracking error)
    J  = sum |j| dt                    (measured jerk)
    T  = sum |tau| dt                  (torque)
    dT = sum_{k>=1} |tau_k - tau_k-1|  (torque change)
    L  = alpha E' + beta J' + gamma T' + delta dT'

Measured acceleration and jerk come from the sampled velocity with
``numpy.gradient`` (defaults). Normalization ``reference`` divides each term by
its value in one reference rollout (the initial gains); ``none`` uses the raw
terms. A diverged or failed rollout costs ``inf`` (the worst possible cost).
"""

from dataclasses import dataclass

import numpy as np

TERMS = ('E', 'J', 'T', 'dT')
TERM_UNITS = {'E': 'rad s', 'J': 'rad/s^2', 'T': 'N m s', 'dT': 'N m'}
"""Units of the raw terms (docs/design.md section 3): E = sum |e| dt, J = sum |jerk| dt,
T = sum |tau| dt, dT = sum |tau_k - tau_{k-1}|. Normalized terms and the cost have none."""
NORMALIZATIONS = ('reference', 'none')
WORST_COST = float('inf')


@dataclass(frozen=True)
class Weights:
    """
    Weights of Eq. 14 (the paper's alpha, beta, gamma and delta).

    Attributes
    ----------
    alpha, beta, gamma, delta : float
        Weights of the error, jerk, torque and torque-change terms.

    """

    alpha: float = 10.0
    beta: float = 0.01
    gamma: float = 0.1
    delta: float = 1.0

    def __post_init__(self):
        """Reject negative or non-finite weights."""
        for name in ('alpha', 'beta', 'gamma', 'delta'):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f'weight {name} must be finite and >= 0, got {value}')

    def as_dict(self):
        """Return the weights keyed by term name."""
        return {'E': self.alpha, 'J': self.beta, 'T': self.gamma, 'dT': self.delta}


def measured_acceleration_and_jerk(qd, dt):
    """
    Return (a, j) from sampled velocities: ``a = gradient(qd, dt)``, ``j = gradient(a, dt)``.

    Parameters
    ----------
    qd : numpy.ndarray
        Velocities, shape (K, n_joints), K >= 2.
    dt : float
        Sample period.

    """
    a = np.gradient(qd, dt, axis=0)
    return a, np.gradient(a, dt, axis=0)


def cost_terms(record):
    """
    Return the raw terms of Eq. 14 for every joint.

    Parameters
    ----------
    record : RolloutRecord
        A rollout with at least two samples.

    Returns
    -------
    dict
        ``{'E': array, 'J': array, 'T': array, 'dT': array}``, one value per joint.

    """
    dt = record.dt
    if record.q.shape[0] < 2:
        nan = np.full(record.q.shape[1] if record.q.ndim == 2 else 2, np.nan)
        return {name: nan.copy() for name in TERMS}
    _, jerk = measured_acceleration_and_jerk(record.qd, dt)
    return {
        'E': np.sum(np.abs(record.q_des - record.q), axis=0) * dt,
        'J': np.sum(np.abs(jerk), axis=0) * dt,
        'T': np.sum(np.abs(record.tau), axis=0) * dt,
        'dT': np.sum(np.abs(np.diff(record.tau, axis=0)), axis=0),
    }


@dataclass(frozen=True)
class Evaluation:
    """
    One candidate's cost for one joint, with every term raw and normalized.

    Attributes
    ----------
    cost : float
        L of Eq. 14 (``inf`` when the rollout diverged or failed).
    raw, normalized : dict
        Terms keyed by 'E', 'J', 'T', 'dT', computed over the samples the rollout has
        (NaN with fewer than two).
    status : str
        The rollout's status.

    """

    cost: float
    raw: dict
    normalized: dict
    status: str


class Objective:
    """
    Eq. 14 for one joint at a time, with a chosen normalization.

    Parameters
    ----------
    weights : Weights
        alpha, beta, gamma, delta.
    normalization : str
        'reference' (divide by the reference terms) or 'none'.
    reference : dict or None
        Raw terms of the reference rollout (from :func:`cost_terms`), required
        for 'reference'.

    """

    def __init__(self, weights=None, normalization='reference', reference=None):
        if normalization not in NORMALIZATIONS:
            raise ValueError(f'normalization must be one of {list(NORMALIZATIONS)}, '
                             f'got {normalization!r}')
        self.weights = Weights() if weights is None else weights
        self.normalization = normalization
        self.reference = None
        if normalization == 'reference':
            if reference is None:
                raise ValueError('normalization reference needs the reference terms')
            self.reference = {name: np.asarray(reference[name], dtype=float)
                              for name in TERMS}
            for name, values in self.reference.items():
                if not np.all(np.isfinite(values)) or np.any(values <= 0):
                    raise ValueError(f'reference term {name} must be positive and finite, '
                                     f'got {values.tolist()}')

    @classmethod
    def from_reference_record(cls, record, weights=None):
        """Build a 'reference' objective from the reference rollout; it must complete."""
        if not record.ok:
            raise ValueError(f'the reference rollout did not complete ({record.status}); '
                             'choose stable initial gains or normalization none')
        return cls(weights, 'reference', cost_terms(record))

    def normalize(self, raw, joint):
        """Return the normalized terms of ``joint`` (index) from raw terms of all joints."""
        if self.reference is None:
            return {name: float(raw[name][joint]) for name in TERMS}
        return {name: float(raw[name][joint] / self.reference[name][joint]) for name in TERMS}

    def evaluate(self, record, joint, raw_all=None):
        """
        Return the :class:`Evaluation` of ``record`` for joint index ``joint``.

        Parameters
        ----------
        record : RolloutRecord
            A rollout (any status).
        joint : int
            0 for joint1, 1 for joint2.
        raw_all : dict or None
            ``cost_terms(record)`` when it was computed already (a worker process of
            :class:`~mjopd_ros.core.parallel.RolloutPool`); None: computed here.

        """
        if raw_all is None:
            raw_all = cost_terms(record)
        raw = {name: float(raw_all[name][joint]) for name in TERMS}
        normalized = self.normalize(raw_all, joint)
        if not record.ok:
            return Evaluation(WORST_COST, raw, normalized, record.status)
        w = self.weights
        cost = (w.alpha * normalized['E'] + w.beta * normalized['J']
                + w.gamma * normalized['T'] + w.delta * normalized['dT'])
        if not np.isfinite(cost):
            cost = WORST_COST
        return Evaluation(float(cost), raw, normalized, record.status)
