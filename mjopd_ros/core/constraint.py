"""
The margin constraint of tuning (docs/design.md section 10) and its search intervals.

A candidate whose joint loops are not stable or miss ``min_pm_deg`` / ``min_gm_db`` is
infeasible: it ranks below every feasible candidate, infeasible ones by their shortfall
(:func:`penalized`). During a GA a candidate is screened on the loops of its joint's
smallest and largest inertia over the task (:meth:`MarginConstraint.screen`); the GA's
answer is then checked on every loop (:meth:`MarginConstraint.check`), and the final
set on every loop of every joint.

The search interval of a joint comes from the margin-feasible region: the bandwidth
rule's gains (``Kp = J_max w^2``, ``Kd = 2 J_max w`` at the largest w that meets the
constraint) times the smallest factor of :data:`BOX_FACTORS` for which every point of
the box's upper edges is infeasible, so the GA's answer is set by Eq. 14 or by the
constraint, never by an arbitrary edge.

All joints together (:mod:`mjopd_ros.core.coupled`, our addition to section 10): a
full gain set is feasible only if the arm's coupled linear loop is stable at every
configuration and payload as well (:meth:`MarginConstraint.check_set`); an unstable
set's shortfall grows with its spectral radius.
"""

import math

from mjopd_ros.core.bounds import SearchBounds
import numpy as np

INFEASIBLE_COST = 1e12
"""The cost of an infeasible candidate is ``INFEASIBLE_COST * (1 + shortfall)``: above any
finite Eq. 14 cost, ordered by the shortfall, below a diverged one (inf)."""
BOX_FACTORS = (2.0, 3.0, 4.0, 6.0, 8.0, 16.0, 32.0)
"""Candidate multiples of the bandwidth gains for a joint's search interval."""
EDGE_POINTS = 9
"""Points of each upper edge checked for infeasibility."""
ACTIVE_PM_DEG = 1.0
ACTIVE_GM_DB = 0.5
"""A margin within these of its limit makes the constraint the active one (``at_bound``)."""
DEFAULT_MIN_PM_DEG = 45.0
DEFAULT_MIN_GM_DB = 6.0
"""The constraint of a URDF robot unless the flags say otherwise."""


def penalized(cost, feasible, shortfall):
    """Return the cost the GA ranks a candidate by (a diverged one stays ``inf``)."""
    if feasible or not math.isfinite(cost):
        return cost
    return INFEASIBLE_COST * (1.0 + shortfall)


def _margins():
    """
    Return :mod:`mjopd_ros.core.joint_margins`, imported on first use.

    It pulls numba and scipy.linalg (about 0.8 s), which the nodes and commands that only
    read this module's defaults (config/schema.py) never need.
    """
    from mjopd_ros.core import joint_margins
    return joint_margins


class MarginConstraint:
    """
    The margin constraint of one task.

    Parameters
    ----------
    task : Task
        The task (its robot, trajectory, control period and sensing).
    min_pm_deg, min_gm_db : float or None
        The limits (None: none on that margin; stability is always asked).

    """

    def __init__(self, task, min_pm_deg=DEFAULT_MIN_PM_DEG, min_gm_db=DEFAULT_MIN_GM_DB):
        self.min_pm_deg = None if min_pm_deg is None else float(min_pm_deg)
        self.min_gm_db = None if min_gm_db is None else float(min_gm_db)
        self.loops = _margins().task_loops(task)
        self._probe = {joint: sorted({int(np.argmin(l.inertias)), int(np.argmax(l.inertias))})
                       for joint, l in self.loops.items()}
        self._bandwidth = {}
        self._task = task
        self._coupled = None

    def as_dict(self):
        """Return ``{'min_pm_deg', 'min_gm_db'}``."""
        return {'min_pm_deg': self.min_pm_deg, 'min_gm_db': self.min_gm_db}

    def shortfall(self, margins):
        """Return ``(feasible, shortfall)`` of a joint's margins."""
        return _margins().margin_shortfall(margins, self.min_pm_deg, self.min_gm_db)

    def screen(self, joint, kp, kd, ki=0.0):
        """Return ``(feasible, shortfall)`` on the joint's extreme-inertia loops."""
        loops = self.loops[joint]
        subset = self._probe[joint] if len(loops.inertias) > 2 else None
        return self.shortfall(_margins().joint_margins(loops, kp, kd, ki, subset=subset))

    def check(self, joint, kp, kd, ki=0.0):
        """Return ``(feasible, shortfall, margins)`` on every loop of the joint."""
        margins = _margins().joint_margins(self.loops[joint], kp, kd, ki)
        return (*self.shortfall(margins), margins)

    @property
    def coupled(self):
        """Return the task's :class:`~mjopd_ros.core.coupled.CoupledLoops` (built once)."""
        if self._coupled is None:
            from mjopd_ros.core.coupled import task_coupled_loops
            self._coupled = task_coupled_loops(self._task)
        return self._coupled

    def check_set(self, kp, kd, ki=None):
        """Return ``(stable, shortfall, spectral radius)`` of all joints together."""
        radius = self.coupled.spectral_radius(kp, kd, ki)
        stable = radius < 1.0
        return stable, 0.0 if stable else _margins().UNSTABLE_SHORTFALL * radius, radius

    def active(self, margins):
        """Return 'pm' or 'gm' when that margin sits at its limit (None otherwise)."""
        if self.min_pm_deg is not None and margins.pm_deg is not None \
                and margins.pm_deg - self.min_pm_deg <= ACTIVE_PM_DEG:
            return 'pm'
        if self.min_gm_db is not None and margins.gm_db is not None \
                and margins.gm_db - self.min_gm_db <= ACTIVE_GM_DB:
            return 'gm'
        return None

    def bandwidth(self, joint):
        """Return the joint's bandwidth-rule gains (computed once)."""
        if joint not in self._bandwidth:
            self._bandwidth[joint] = _margins().bandwidth_gains(
                self.loops[joint], self.min_pm_deg, self.min_gm_db)
        return self._bandwidth[joint]

    def _edges_infeasible(self, joint, kp_hi, kd_hi):
        fractions = np.linspace(0.0, 1.0, EDGE_POINTS)
        points = [(kp_hi, f * kd_hi) for f in fractions] + \
            [(f * kp_hi, kd_hi) for f in fractions]
        return not any(self.screen(joint, kp, kd)[0] for kp, kd in points)

    def search_box(self, joint):
        """
        Return ``((0, Kp_hi), (0, Kd_hi))`` around the joint's margin-feasible region.

        None when the bandwidth rule finds no feasible gains for the joint.
        """
        bw = self.bandwidth(joint)
        if bw.kp is None:
            return None
        for factor in BOX_FACTORS:
            kp_hi, kd_hi = factor * bw.kp, factor * bw.kd
            if self._edges_infeasible(joint, kp_hi, kd_hi):
                break
        return (0.0, kp_hi), (0.0, kd_hi)

    def search_bounds(self, joints, ki=None):
        """
        Return the :class:`~mjopd_ros.core.bounds.SearchBounds` (kind 'margins') of ``joints``.

        Each joint's :meth:`search_box`; ``ki`` the Ki intervals of PID tuning (None: PD).

        Raises
        ------
        ValueError
            A joint for which no gains of the bandwidth rule meet the constraint.

        """
        boxes = []
        for joint in joints:
            box = self.search_box(joint)
            if box is None:
                raise ValueError(f'no gains of the bandwidth rule give {joint} the margins '
                                 f'{self.describe()}: {self.bandwidth(joint).reason}')
            boxes.append(box)
        return SearchBounds(kp=tuple(b[0] for b in boxes), kd=tuple(b[1] for b in boxes),
                            kind='margins', joints=tuple(joints), ki=ki)

    def describe(self):
        """Return the constraint in words (``PM >= 45 deg, GM >= 6 dB, stable``)."""
        parts = ([] if self.min_pm_deg is None else [f'PM >= {self.min_pm_deg:g} deg']) + \
            ([] if self.min_gm_db is None else [f'GM >= {self.min_gm_db:g} dB'])
        return ', '.join(parts + ['stable'])
