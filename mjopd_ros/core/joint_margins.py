"""
A joint's stability margins over its task, the constraint and the bandwidth rule.

docs/design.md section 10. Joint j's loops (:func:`task_loops`): ``J = M(q)_jj`` at the
21 configurations ``q_des`` of samples ``k = round(i N / 20)``, i = 0..20 (N the task's
last sample index, Python's ``round``; every joint at its desired position), for each
payload of {0, rated} (0 alone without a rated payload; a point mass at the tool point,
:meth:`~mjopd_ros.core.chain.ChainRobot.with_payload`), ``b`` = the joint's viscous
damping, the task's control period and sensing (``velocity_estimate``,
``filter_coefficient(dt)``, ``command_delay``). Inertias within a relative
:data:`SAME_INERTIA` of each other are one loop, analysed once
(:func:`~mjopd_ros.core.margins.batch_margins`), represented by its first
(sample, payload) in the order sample, then payload.

A joint's margins (:func:`joint_margins`): ``pm_deg`` and ``gm_db`` the minimum over its
loops (None when no loop has that crossover), ``stable`` only if every loop is, and the
worst loop: an unstable one first, then the lowest PM (a loop without a gain crossover
counts as PM +inf), then the lowest GM (likewise), then the lowest sample, then the
lowest payload; ``crossover_hz`` is the worst loop's PM-defining crossover.
"""

from dataclasses import dataclass
import math

from mjopd_ros.core.chain_rollout import mass_matrix as chain_mass_matrix
from mjopd_ros.core.margins import batch_margins, Controller
import numpy as np

CONFIGURATIONS = 20
"""The configurations are samples ``round(i N / CONFIGURATIONS)``, i = 0..CONFIGURATIONS."""
SAME_INERTIA = 1e-9
"""Relative difference below which two inertias are one loop (round-off of M(q))."""
UNSTABLE_SHORTFALL = 1e3
"""Shortfall of an unstable loop, on top of its missing margins (see margin_shortfall)."""
BANDWIDTH_POINTS = 200
BANDWIDTH_ZETA = 1.0


def configuration_samples(last_sample):
    """Return the samples ``round(i N / 20)``, i = 0..20, of a task whose last is N."""
    return [int(round(i * last_sample / CONFIGURATIONS)) for i in range(CONFIGURATIONS + 1)]


def task_payloads(robot, payload=None):
    """Return the payloads (kg) of the analysis: ``(payload,)``, else (0, rated) or (0,)."""
    if payload is not None:
        payload = float(payload)
        if not (math.isfinite(payload) and payload >= 0):
            raise ValueError(f'payload must be finite and >= 0 kg, got {payload!r}')
        return (payload,)
    rated = float(robot.payload_kg)
    return (0.0, rated) if rated > 0 else (0.0,)


def mass_diagonals(robot, positions, payload=0.0):
    """Return ``M(q)_jj`` of each row of ``positions``, shape (configurations, joints)."""
    positions = np.asarray(positions, dtype=float)
    loaded = robot.with_payload(payload)
    return np.array([np.diag(chain_mass_matrix(loaded, q)) for q in positions])


@dataclass(frozen=True)
class JointLoops:
    """
    The loops of one joint over its task (see the module text).

    Attributes
    ----------
    joint : str
        The joint's name.
    inertias : tuple of float
        One ``J`` per distinct loop (kg m^2).
    where : tuple of (int, float)
        Per loop, its first (sample, payload_kg).
    damping : float
        ``b`` (N m s/rad).
    dt : float
        Control period (s).
    delay : int
        Command delay (samples).
    velocity_estimate : str
        'exact' or 'difference'.
    filter_coefficient : float
        The low-pass coefficient ``a``.

    """

    joint: str
    inertias: tuple
    where: tuple
    damping: float
    dt: float
    delay: int
    velocity_estimate: str
    filter_coefficient: float

    @property
    def j_max(self):
        """Return the largest inertia of the joint's loops."""
        return max(self.inertias)

    def controller(self, kp, kd, ki=0.0):
        """Return the :class:`~mjopd_ros.core.margins.Controller` of these gains."""
        return Controller(self.dt, kp, kd, ki, self.delay, self.velocity_estimate,
                          self.filter_coefficient)


def _distinct(values, keys):
    """Group ``values`` within SAME_INERTIA; return (representative values, first keys)."""
    order = sorted(range(len(values)), key=lambda i: (values[i], keys[i]))
    groups = []
    for i in order:
        if groups and values[i] - groups[-1][0] <= SAME_INERTIA * groups[-1][0]:
            groups[-1][1].append(i)
        else:
            groups.append((values[i], [i]))
    firsts = sorted((min(members, key=lambda i: keys[i]) for _, members in groups),
                    key=lambda i: keys[i])
    return tuple(float(values[i]) for i in firsts), tuple(keys[i] for i in firsts)


def task_loops(task, payloads=None):
    """
    Return ``{joint: JointLoops}`` of a task (mass matrices computed once).

    Parameters
    ----------
    task : mjopd_ros.core.rollout.Task
        The task (its robot, trajectory, control period and sensing).
    payloads : sequence of float, optional
        The payloads (kg); default :func:`task_payloads` (0 and the rated payload).

    """
    robot = task.robot
    payloads = task_payloads(robot) if payloads is None else \
        tuple(p for value in payloads for p in task_payloads(robot, value))
    trajectory = task.trajectory
    samples = configuration_samples(trajectory.n_samples - 1)
    positions = trajectory.position[samples]
    diagonals = {m: mass_diagonals(robot, positions, m) for m in payloads}
    keys = [(k, m) for k in samples for m in payloads]
    sensing = task.sensing
    dt = float(task.control_period)
    out = {}
    for j, joint in enumerate(task.joints):
        values = [float(diagonals[m][i, j]) for i in range(len(samples)) for m in payloads]
        inertias, where = _distinct(values, keys)
        out[joint] = JointLoops(joint, inertias, where, float(robot.viscous[j]), dt,
                                int(sensing.command_delay), sensing.velocity_estimate,
                                float(sensing.filter_coefficient(dt)))
    return out


@dataclass(frozen=True)
class JointMargins:
    """
    A joint's margins over its loops.

    Attributes
    ----------
    pm_deg, gm_db : float or None
        The lowest phase (deg) and gain (dB) margins of its loops (None: no crossover).
    crossover_hz : float or None
        The worst loop's PM-defining gain crossover (Hz).
    stable : bool
        Every loop stable.
    worst_sample : int
        The worst loop's sample.
    worst_payload_kg : float
        The worst loop's payload.
    worst_inertia : float
        The worst loop's ``J`` (kg m^2).
    worst : mjopd_ros.core.margins.LoopMargins
        The worst loop's margins.

    """

    pm_deg: object
    gm_db: object
    crossover_hz: object
    stable: bool
    worst_sample: int
    worst_payload_kg: float
    worst_inertia: float
    worst: object

    def as_dict(self):
        """Return the JSON of ``mjopd margins`` for the joint."""
        return {'pm_deg': self.pm_deg, 'gm_db': self.gm_db, 'crossover_hz': self.crossover_hz,
                'stable': self.stable,
                'worst': {'sample': self.worst_sample, 'payload_kg': self.worst_payload_kg}}


def _minimum(values):
    values = [v for v in values if v is not None]
    return min(values) if values else None


def _inf(value):
    return math.inf if value is None else value


def joint_margins(loops, kp, kd, ki=0.0, subset=None):
    """
    Return the :class:`JointMargins` of gains ``kp, kd, ki`` on ``loops`` (a JointLoops).

    ``subset`` (indices into ``loops.inertias``) analyses only those loops.
    """
    ctrl = loops.controller(kp, kd, ki)
    index = range(len(loops.inertias)) if subset is None else list(subset)
    inertias = [loops.inertias[i] for i in index]
    results = batch_margins(inertias, loops.damping, ctrl)
    where = [loops.where[i] for i in index]
    worst = min(range(len(results)), key=lambda i: (
        results[i].stable, _inf(results[i].pm_deg), _inf(results[i].gm_db), where[i]))
    w = results[worst]
    return JointMargins(_minimum(r.pm_deg for r in results),
                        _minimum(r.gm_db for r in results), w.crossover_hz,
                        all(r.stable for r in results), int(where[worst][0]),
                        float(where[worst][1]), float(inertias[worst]), w)


def task_margins(task, kp, kd, ki=None, payloads=None):
    """
    Return ``{joint: JointMargins}`` of a task's gains (one per joint, chain order).

    ``ki`` None is PD; ``payloads`` as :func:`task_loops`.
    """
    loops = task_loops(task, payloads)
    ki = [0.0] * len(loops) if ki is None else ki
    return {joint: joint_margins(loops[joint], float(kp[j]), float(kd[j]), float(ki[j]))
            for j, joint in enumerate(loops)}


def margin_shortfall(margins, min_pm_deg=None, min_gm_db=None):
    """
    Return ``(feasible, shortfall)`` of margins against the constraint.

    ``shortfall`` = the phase margin missing (deg, ``max(0, min_pm_deg - pm_deg)``) + the
    gain margin missing (dB, likewise) + :data:`UNSTABLE_SHORTFALL` when not stable; a
    limit of None asks nothing, a margin of None (no crossover) misses nothing.
    ``feasible`` is ``shortfall == 0`` (stable, both limits met). ``margins`` is a
    :class:`JointMargins` or a :class:`~mjopd_ros.core.margins.LoopMargins`.
    """
    shortfall = 0.0
    if min_pm_deg is not None and margins.pm_deg is not None:
        shortfall += max(0.0, float(min_pm_deg) - margins.pm_deg)
    if min_gm_db is not None and margins.gm_db is not None:
        shortfall += max(0.0, float(min_gm_db) - margins.gm_db)
    if not margins.stable:
        shortfall += UNSTABLE_SHORTFALL
    return shortfall == 0.0, shortfall


@dataclass(frozen=True)
class BandwidthGains:
    """
    The bandwidth rule's gains of one joint (``kp`` None when no w of the grid serves).

    Attributes
    ----------
    kp, kd : float or None
        ``J_max w^2`` and ``2 zeta J_max w``.
    omega : float or None
        The chosen w (rad/s).
    j_max : float
        The largest ``M_jj`` over the loops (kg m^2).
    margins : JointMargins or None
        The margins of the gains.
    reason : str
        Empty, or why no gains were found.

    """

    kp: object
    kd: object
    omega: object
    j_max: float
    margins: object
    reason: str = ''


def bandwidth_grid(dt):
    """Return the w of the bandwidth rule: ``geomspace(1, pi / (2 dt), 200)`` rad/s."""
    return np.geomspace(1.0, math.pi / (2.0 * dt), BANDWIDTH_POINTS)


def bandwidth_gains(loops, min_pm_deg=None, min_gm_db=None):
    """
    Return the :class:`BandwidthGains` of one joint (docs/design.md section 10).

    ``Kp = J_max w^2``, ``Kd = 2 zeta J_max w``, ``zeta = 1``, with the largest w of
    :func:`bandwidth_grid` whose joint margins are stable and meet the limits (None: no
    requirement). Every w is first tried on the loops of the smallest and the largest
    inertia (one batch); from the top, the first w they pass is checked on all loops.
    """
    j_max = loops.j_max
    grid = bandwidth_grid(loops.dt)[::-1]
    probe = sorted({int(np.argmin(loops.inertias)), int(np.argmax(loops.inertias))})
    inertias = np.repeat([loops.inertias[i] for i in probe], grid.size)
    omega = np.tile(grid, len(probe))
    results = batch_margins(inertias, loops.damping, loops.controller(0.0, 0.0),
                            kp=j_max * omega ** 2, kd=2.0 * BANDWIDTH_ZETA * j_max * omega)
    passed = np.array([margin_shortfall(r, min_pm_deg, min_gm_db)[0] for r in results])
    passed = passed.reshape(len(probe), grid.size).all(axis=0)
    for w in grid[passed]:
        kp, kd = j_max * w ** 2, 2.0 * BANDWIDTH_ZETA * j_max * w
        margins = joint_margins(loops, kp, kd)
        if margin_shortfall(margins, min_pm_deg, min_gm_db)[0]:
            return BandwidthGains(float(kp), float(kd), float(w), float(j_max), margins)
    limits = ', '.join(text for text in (
        None if min_pm_deg is None else f'PM >= {min_pm_deg:g} deg',
        None if min_gm_db is None else f'GM >= {min_gm_db:g} dB') if text) or 'stability'
    return BandwidthGains(None, None, None, float(j_max), None,
                          f'{loops.joint}: no bandwidth from {grid[-1]:g} to {grid[0]:.6g} '
                          f'rad/s gives {limits} over the task')


def worst_margins(loops_per_plant, kp, kd, ki=None):
    """
    Return ``{joint: {'pm_deg', 'gm_db', 'stable'}}``: the worst over several plants.

    ``loops_per_plant`` is a list of :func:`task_loops` results (the nominal plant and
    sampled ones); PM and GM the lowest over every plant (None when no plant has that
    crossover), ``stable`` only if every plant's loops are.
    """
    out = {}
    for j, joint in enumerate(loops_per_plant[0]):
        margins = [joint_margins(loops[joint], float(kp[j]), float(kd[j]),
                                 0.0 if ki is None else float(ki[j]))
                   for loops in loops_per_plant]
        out[joint] = {'pm_deg': _minimum(m.pm_deg for m in margins),
                      'gm_db': _minimum(m.gm_db for m in margins),
                      'stable': all(m.stable for m in margins)}
    return out
