"""
Search intervals of the GA, per joint, and the detection of gains tuned onto their edge.

The paper searches ``0 < Kp < 1e4``, ``0 < Kd < 1e3`` (Eq. 15) and says the
intervals "were selected based on the values obtained for them by the
Ziegler-Nichols (ZN) method" (Section IV). Both readings are here:

* :func:`fixed_bounds`: one box for every joint (default the Eq. 15 box);
* :func:`zn_bounds`: each joint's Kp interval is ``kp_factors`` times that
  joint's ZN Kp, its Kd interval ``kd_factors`` times its ZN Kd. The ZN
  gains are the paper's ZN-PD preset (``zn-pd-paper``: Kp = (8550, 160),
  Kd = (415, 15)) or our own experiment (:func:`zn_gains_of`, from
  :mod:`mjopd_ros.core.ziegler_nichols` results).

Default ZN factors (:data:`ZN_KP_FACTORS`, :data:`ZN_KD_FACTORS`): Kp in
[0.1, 10] x ZN Kp, Kd in [0.1, 30] x ZN Kd. Our reading of "selected based
on" the ZN values: round factors, one decade below the ZN gains, wide enough
above them to contain the paper's own result, whose Table I MJ-OPD gains are
(0.66, 9.3) x the ZN Kp and (2.3, 28) x the ZN Kd of joints (1, 2). With the
paper's ZN gains that gives joint1 Kp in [855, 85500], Kd in [41.5, 12450];
joint2 Kp in [16, 1600], Kd in [1.5, 450].

**Bound hit.** A tuned gain is *at* an edge of its interval ``[lo, hi]`` when
it lies within ``tolerance`` (default 1 %) of the interval's width from it:
``gain - lo <= 0.01 (hi - lo)`` (lower) or ``hi - gain <= 0.01 (hi - lo)``
(upper). A GA result there means the search was decided by the interval, not
by the objective.
"""

from dataclasses import dataclass
import math
import numbers

from mjopd_ros.core.gains import preset
from mjopd_ros.core.paper import JOINT_NAMES

FIXED_KP = (0.0, 1e4)
"""The paper's Kp interval (Eq. 15)."""
FIXED_KD = (0.0, 1e3)
"""The paper's Kd interval (Eq. 15)."""
ZN_KP_FACTORS = (0.1, 10.0)
"""Default Kp interval of the ``zn`` reading, as multiples of the joint's ZN Kp."""
ZN_KD_FACTORS = (0.1, 30.0)
"""Default Kd interval of the ``zn`` reading, as multiples of the joint's ZN Kd."""
ZN_KI_FACTORS = (0.0, 10.0)
"""Default Ki interval of PID tuning, as multiples of the joint's ZN-PID Ki (0: PD inside)."""
FIXED_KI = (0.0, 1e5)
"""The Ki interval of the fixed box for PID tuning (N m/(rad s)): ten times the Kp box, per s."""
HIT_TOLERANCE = 0.01
"""A gain within this fraction of its interval's width from an edge is at that edge."""
KINDS = ('fixed', 'zn', 'margins')
GAINS = ('p', 'd')


def check_interval(values, name):
    """
    Return ``values`` as a ``(low, high)`` float pair with finite ``0 <= low < high``.

    Raises
    ------
    ValueError
        Naming ``name``, the bad value and what is allowed.

    """
    return _ordered(values, name, 'gains are non-negative')


def check_factors(values, name):
    """
    Return ZN factors ``(low, high)`` as floats with finite ``0 <= low < high``.

    Raises
    ------
    ValueError
        Naming ``name``, the bad value and what is allowed.

    """
    return _ordered(values, name, 'a multiple of a ZN gain')


def _ordered(values, name, why):
    low, high = _pair(values, name)
    if low < 0:
        raise ValueError(f'{name} low must be >= 0 ({why}), got {low}')
    if not low < high:
        raise ValueError(f'{name} needs low < high, got [{low}, {high}]')
    return low, high


def _pair(values, name):
    try:
        items = list(values)
    except TypeError:
        raise ValueError(f'{name} needs 2 numbers [low, high], got {values!r}') from None
    if len(items) != 2:
        raise ValueError(f'{name} needs 2 numbers [low, high], got {len(items)}: {items}')
    out = []
    for v in items:
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise ValueError(f'{name} needs numbers, got {type(v).__name__} {v!r}')
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f'{name} needs finite numbers, got {v}')
        out.append(v)
    return tuple(out)


@dataclass(frozen=True)
class SearchBounds:
    """
    The GA's search intervals of every joint.

    Attributes
    ----------
    kp, kd : tuple
        ``((low, high), ...)``: the Kp (Kd) interval of each joint, in chain order.
    kind : str
        'fixed', 'zn' or 'margins' (what the intervals were made from; informative:
        'margins' is the margin-feasible region of docs/design.md section 10,
        :meth:`mjopd_ros.core.constraint.MarginConstraint.search_bounds`).
    joints : tuple of str
        The joint names (default the paper arm's joint1, joint2).
    ki : tuple or None
        The Ki interval of each joint, for PID tuning (None: PD only).

    """

    kp: tuple = (FIXED_KP, FIXED_KP)
    kd: tuple = (FIXED_KD, FIXED_KD)
    kind: str = 'fixed'
    joints: tuple = JOINT_NAMES
    ki: tuple = None

    def __post_init__(self):
        """Validate every interval (ValueError naming the bad one)."""
        if self.kind not in KINDS:
            raise ValueError(f'bounds kind must be one of {list(KINDS)}, got {self.kind!r}')
        object.__setattr__(self, 'joints', tuple(self.joints))
        for gain in ('kp', 'kd') + (('ki',) if self.ki is not None else ()):
            intervals = getattr(self, gain)
            if len(intervals) != len(self.joints):
                raise ValueError(f'{gain} bounds need one interval per joint '
                                 f'{list(self.joints)}, got {len(intervals)}')
            checked = tuple(check_interval(iv, f'{name} {gain} bounds')
                            for name, iv in zip(self.joints, intervals))
            object.__setattr__(self, gain, checked)

    def for_joint(self, joint):
        """Return ``((kp_low, kp_high), (kd_low, kd_high))`` of a joint name or index."""
        j = self.joints.index(joint) if isinstance(joint, str) else int(joint)
        return self.kp[j], self.kd[j]

    def gene_bounds(self, joint, controller='pd'):
        """Return a joint's intervals in chromosome order: (Kp, Kd), or (Kp, Ki, Kd) for pid."""
        kp, kd = self.for_joint(joint)
        if controller == 'pd':
            return kp, kd
        if self.ki is None:
            raise ValueError('PID tuning needs Ki intervals (SearchBounds.ki)')
        j = self.joints.index(joint) if isinstance(joint, str) else int(joint)
        return kp, self.ki[j], kd

    def as_dict(self):
        """Return ``{joint: {'p': [lo, hi], 'd': [lo, hi]}, 'kind': ...}`` (JSON-ready)."""
        out = {name: {'p': list(self.kp[j]), 'd': list(self.kd[j])}
               for j, name in enumerate(self.joints)}
        if self.ki is not None:
            for j, name in enumerate(self.joints):
                out[name]['i'] = list(self.ki[j])
        out['kind'] = self.kind
        return out


def fixed_bounds(kp_bounds=FIXED_KP, kd_bounds=FIXED_KD, joints=JOINT_NAMES, ki_bounds=None):
    """Return :class:`SearchBounds` with the same box for every joint of ``joints``."""
    kp = check_interval(kp_bounds, 'kp_bounds')
    kd = check_interval(kd_bounds, 'kd_bounds')
    joints = tuple(joints)
    ki = None if ki_bounds is None else (check_interval(ki_bounds, 'ki_bounds'),) * len(joints)
    return SearchBounds(kp=(kp,) * len(joints), kd=(kd,) * len(joints), joints=joints, ki=ki)


def zn_bounds(zn_kp=None, zn_kd=None, kp_factors=ZN_KP_FACTORS, kd_factors=ZN_KD_FACTORS,
              joints=JOINT_NAMES, zn_ki=None, ki_factors=ZN_KI_FACTORS):
    """
    Return :class:`SearchBounds` as multiples of each joint's ZN gains.

    Parameters
    ----------
    zn_kp, zn_kd : sequence of float or None
        ZN Kp and Kd of each joint in chain order, each > 0 (default: the paper's
        ``zn-pd-paper`` preset, for the paper arm only).
    kp_factors, kd_factors : (float, float)
        ``[low, high]`` multiples, ``0 <= low < high``.
    joints : sequence of str
        The joint names (the paper's ZN gains are for its arm only).
    zn_ki, ki_factors : sequence of float or None, (float, float)
        ZN-PID Ki of each joint and its multiples, for PID tuning (None: PD).

    Raises
    ------
    ValueError
        Naming the bad gain or factor and what is allowed.

    """
    joints = tuple(joints)
    if (zn_kp is None or zn_kd is None) and joints != JOINT_NAMES:
        raise ValueError(f"ZN gains are needed: the paper's are for its arm (joint1, joint2), "
                         f'not for {", ".join(joints)}')
    paper_kp, paper_kd = preset('zn-pd-paper')
    zn_kp = paper_kp if zn_kp is None else zn_kp
    zn_kd = paper_kd if zn_kd is None else zn_kd
    kp_factors = check_factors(kp_factors, 'kp_factors')
    kd_factors = check_factors(kd_factors, 'kd_factors')
    intervals = {'ki': None}
    gains = [('kp', zn_kp, kp_factors), ('kd', zn_kd, kd_factors)]
    if zn_ki is not None:
        gains.append(('ki', zn_ki, check_factors(ki_factors, 'ki_factors')))
    for gain, values, factors in gains:
        values = list(values)
        if len(values) != len(joints):
            raise ValueError(f'ZN {gain} needs one value per joint {list(joints)}, '
                             f'got {len(values)}')
        out = []
        for name, v in zip(joints, values):
            if isinstance(v, bool) or not isinstance(v, numbers.Real) \
                    or not (math.isfinite(v) and v > 0):
                raise ValueError(f'ZN {gain} of {name} must be a finite number > 0 '
                                 f'(the interval is a multiple of it), got {v!r}')
            out.append((factors[0] * float(v), factors[1] * float(v)))
        intervals[gain] = tuple(out)
    return SearchBounds(kp=intervals['kp'], kd=intervals['kd'], kind='zn', joints=joints,
                        ki=intervals['ki'])


def zn_gains_of(results, joints=JOINT_NAMES):
    """
    Return ``(kp, kd)`` tuples of our ZN experiment's results, in the order of ``joints``.

    Parameters
    ----------
    results : mapping
        ``{joint name: ZNResult}`` (``mjopd zn``), one per joint.
    joints : sequence of str
        The robot's joints in chain order.

    """
    missing = [name for name in joints if name not in results]
    if missing:
        raise ValueError(f'ZN results needed for every joint, missing {missing}')
    return (tuple(float(results[n].kp) for n in joints),
            tuple(float(results[n].kd) for n in joints))


def bound_hits(gains, bounds, tolerance=HIT_TOLERANCE):
    """
    Return the tuned gains that ended at an edge of their interval.

    Parameters
    ----------
    gains : mapping
        ``{joint: {'p': Kp, 'd': Kd}}`` (a tuning summary's ``gains``); joints
        missing from it are skipped.
    bounds : SearchBounds
        The intervals searched.
    tolerance : float
        Fraction of an interval's width, in [0, 0.5).

    Returns
    -------
    list of dict
        ``{'joint', 'gain': 'p'|'d', 'bound': 'lower'|'upper'}``, joints in
        the chain order of ``bounds``, p before d.

    """
    if isinstance(tolerance, bool) or not isinstance(tolerance, numbers.Real) \
            or not 0 <= tolerance < 0.5:
        raise ValueError(f'tolerance must be a number in [0, 0.5), got {tolerance!r}')
    hits = []
    for name in bounds.joints:
        if name not in gains:
            continue
        intervals = dict(zip(GAINS, bounds.for_joint(name)))
        for gain in GAINS:
            low, high = intervals[gain]
            value = float(gains[name][gain])
            margin = tolerance * (high - low)
            if value - low <= margin:
                hits.append({'joint': name, 'gain': gain, 'bound': 'lower'})
            elif high - value <= margin:
                hits.append({'joint': name, 'gain': gain, 'bound': 'upper'})
    return hits
