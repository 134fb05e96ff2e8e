"""
How gains sets fare on fresh sampled plants: ``mjopd robustness``'s numerics (no rclpy).

Every gains set is rolled out on the nominal plant and on the same ``samples`` plants
of docs/design.md section 8, drawn with :func:`evaluation_plants`:
``sample_plants(robot, samples, seed + 2**32)``. Tuning draws its plants with a
``robust_seed`` from 0 to 2**32 - 1, so an evaluation seed from 0 to 2**32 - 1 never
names a tuning seed's stream: the gains are never scored on the plants they were
tuned on.

Per gains set, joint and metric (:mod:`mjopd_ros.core.metrics`, true state) the
report gives the nominal value, the median, the 90th percentile
(``numpy.percentile``, linear) and the worst (the largest: every metric and the cost
are better when lower) over the sampled rollouts that completed; a diverged rollout
has no metrics and is counted. The cost is Eq. 14 per joint with the ``reference``
normalization on the same plant: the reference rollout is the **first** gains set's
on that plant (so its own cost is 11.11 on every plant), the nominal cost uses the
first set's nominal rollout. A diverged rollout's cost is infinite and enters the
cost's statistics (JSON ``null`` stands for infinity); a plant whose reference
rollout diverges gives every set an infinite cost there (``reference_diverged``).

**Saturated chatter** (a sampled loop past its stability limit, bang-bang at the
torque limit instead of diverging): a completed rollout chatters when, on some
joint, the applied torque is at its limit (``|tau_k| >= (1 - 1e-9) limit``) on at
least :data:`CHATTER_AT_LIMIT` (5 %) of its samples and changes sign
(``tau_k tau_{k-1} < 0``) on at least :data:`CHATTER_FLIPS` (10 %) of its steps
(:func:`mjopd_ros.core.final_check.torque_flags`, the rule's one definition).
``saturated`` counts the completed rollouts with the torque at its limit on at least
5 % of the samples on some joint, whether or not it changes sign (an arm that the
controller lets fall away saturates without chattering).
"""

from dataclasses import dataclass
import math
import os

from mjopd_ros.core.final_check import at_limit_fraction, CHATTER_AT_LIMIT, CHATTER_FLIPS
from mjopd_ros.core.final_check import torque_flags
from mjopd_ros.core.joint_margins import task_loops, worst_margins
from mjopd_ros.core.metrics import metrics, UNITS
from mjopd_ros.core.objective import Objective
from mjopd_ros.core.robust import sample_plants, sampled_task
from mjopd_ros.core.rollout import simulate
import numpy as np

SEED_OFFSET = 2 ** 32
"""Added to the evaluation seed: tuning's robust seeds are below it."""
METRICS = tuple(UNITS)
STATS = ('nominal', 'median', 'p90', 'worst')
TABLE = 'robustness.md'
COST_FIGURE = 'robustness_cost.png'
METRICS_FIGURE = 'robustness_metrics.png'
FIGURE_METRICS = ('accel_sq_error', 'jerk_max', 'jerk_sq_error', 'torque_max')
"""The metrics of the paper's claims (Tables II-V), in the metrics figure."""
COST_UNIT = 'unitless'


@dataclass(frozen=True)
class GainsSet:
    """
    One gains set to evaluate.

    Attributes
    ----------
    label : str
        The preset name, the file path or ``kp/kd``.
    kp, kd : tuple of float
        Per joint, chain order.
    ki, i_clamp_min, i_clamp_max : tuple of float or None
        The integral term (PID) and its clamps (N m), None for PD.

    """

    label: str
    kp: tuple
    kd: tuple
    ki: tuple = None
    i_clamp_min: tuple = None
    i_clamp_max: tuple = None

    def run(self, task):
        """Return the rollout record of this set on ``task``."""
        if self.ki is None:
            return simulate(task, self.kp, self.kd)
        return simulate(task, self.kp, self.kd, self.ki, self.i_clamp_min, self.i_clamp_max)

    def gains_dict(self, joints):
        """Return ``{joint: {p, d}}`` (with ``i, i_clamp_max, i_clamp_min`` for PID)."""
        out = {}
        for j, name in enumerate(joints):
            out[name] = {'p': float(self.kp[j]), 'd': float(self.kd[j])}
            if self.ki is not None:
                out[name].update(i=float(self.ki[j]), i_clamp_max=float(self.i_clamp_max[j]),
                                 i_clamp_min=float(self.i_clamp_min[j]))
        return out


def evaluation_plants(robot, samples, seed):
    """Return the ``samples`` plants of an evaluation seed (never a tuning seed's)."""
    return sample_plants(robot, samples, int(seed) + SEED_OFFSET)


def saturated(record, limits):
    """Return per joint whether the torque is at its limit on >= 5 % of the samples."""
    return [bool(a >= CHATTER_AT_LIMIT) for a in at_limit_fraction(record.tau, limits)]


def saturated_chatter(record, limits):
    """Return per joint whether a rollout chatters at the torque limit (module text)."""
    return torque_flags(record.tau, limits)[1]


def _costs(record, objective, n):
    if objective is None:
        return [math.inf] * n
    return [objective.evaluate(record, j).cost for j in range(n)]


def _objective(reference):
    return Objective.from_reference_record(reference) if reference.ok else None


def percentile(values, q):
    """
    Return the ``q``-th percentile of ``values`` (numpy's linear rule; infinities last).

    Equal to ``numpy.percentile`` on finite values; with infinite costs the
    interpolation toward an infinite neighbour is infinite, and none is NaN.
    """
    ordered = np.sort(np.asarray(values, dtype=float))
    h = (ordered.size - 1) * q / 100.0
    low = int(math.floor(h))
    high = min(low + 1, ordered.size - 1)
    fraction = h - low
    if fraction == 0 or ordered[high] == ordered[low]:
        return float(ordered[low])
    if not math.isfinite(ordered[high]):
        return math.inf
    return float(ordered[low] + fraction * (ordered[high] - ordered[low]))


def _stats(nominal, values):
    """Return ``{nominal, median, p90, worst}`` (None where there is no value)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {'nominal': nominal, 'median': None, 'p90': None, 'worst': None}
    return {'nominal': nominal, 'median': percentile(values, 50),
            'p90': percentile(values, 90), 'worst': float(np.max(values))}


def evaluate(task, sets, samples, seed, progress=None):
    """
    Roll every gains set out on the nominal plant and the sampled ones; return the report.

    Parameters
    ----------
    task : Task
        The task (robot, sensing); each sampled plant replaces its robot and noise seed.
    sets : sequence of GainsSet
        In the order given; the first is the reference of the cost's normalization.
    samples : int
        Sampled plants (1 to :data:`mjopd_ros.core.robust.MAX_SAMPLES`).
    seed : int
        The evaluation seed (0 to 2**32 - 1).
    progress : callable or None
        Called with ``(done, total)`` rollouts.

    Returns
    -------
    tuple
        ``(report, sample_metrics)``: the JSON of ``mjopd robustness --json``
        (infinities as ``math.inf``; see :func:`json_ready`) and per set
        ``{joint: {metric: [value per completed sampled rollout]}}`` (the box plots).

    """
    if not sets:
        raise ValueError('robustness needs at least one gains set')
    joints = task.joints
    n = len(joints)
    plants = evaluation_plants(task.robot, samples, seed)
    tasks = [sampled_task(task, p) for p in plants]
    nominal_records = [s.run(task) for s in sets]
    nominal_objective = _objective(nominal_records[0])
    objectives = []
    per_set = [{'records': [], 'costs': []} for _ in sets]
    total = len(sets) * (len(tasks) + 1)
    done = len(sets)
    for plant_task in tasks:
        records = [s.run(plant_task) for s in sets]
        objective = _objective(records[0])
        objectives.append(objective)
        for out, record in zip(per_set, records):
            out['records'].append(_summary(record, plant_task.robot.torque_limits))
            out['costs'].append(_costs(record, objective, n))
        done += len(sets)
        if progress is not None:
            progress(done, total)
    result_sets, sample_metrics = [], []
    loops = [task_loops(t) for t in [task] + tasks]
    for s, nominal, out in zip(sets, nominal_records, per_set):
        result, values = _set_result(s, joints, nominal, nominal_objective, out, n)
        result['margins'] = worst_margins(loops, s.kp, s.kd, s.ki)
        result_sets.append(result)
        sample_metrics.append(values)
    report = {
        'samples': int(samples), 'seed': int(seed), 'plant_seed': int(seed) + SEED_OFFSET,
        'robot': task.robot.name, 'sensing': task.sensing.as_dict(),
        'reference': sets[0].label, 'reference_diverged': sum(o is None for o in objectives),
        'chatter_rule': {'at_limit_fraction': CHATTER_AT_LIMIT,
                         'sign_change_fraction': CHATTER_FLIPS},
        'plants': [p.as_dict() for p in plants], 'sets': result_sets}
    return report, sample_metrics


def _summary(record, limits):
    """Return what the report keeps of one sampled rollout (not the arrays)."""
    ok = record.ok
    return {'ok': ok, 'diverged': record.diverged,
            'metrics': metrics(record) if ok else None,
            'chatter': saturated_chatter(record, limits) if ok else None,
            'saturated': saturated(record, limits) if ok else None}


def _set_result(s, joints, nominal, nominal_objective, out, n):
    nominal_metrics = metrics(nominal) if nominal.ok else None
    nominal_costs = _costs(nominal, nominal_objective, n)
    completed = [r for r in out['records'] if r['ok']]
    chatter_joints = {name: sum(r['chatter'][j] for r in completed)
                      for j, name in enumerate(joints)}
    values = {name: {key: [r['metrics'][name][key] for r in completed] for key in METRICS}
              for name in joints}
    per_metric = {}
    cost = {}
    for j, name in enumerate(joints):
        per_metric[name] = {
            key: _stats(None if nominal_metrics is None else nominal_metrics[name][key],
                        values[name][key])
            for key in METRICS}
        cost[name] = _stats(nominal_costs[j], [c[j] for c in out['costs']])
    result = {
        'label': s.label, 'gains': s.gains_dict(joints), 'nominal_status': nominal.status,
        'diverged': sum(r['diverged'] for r in out['records']),
        'failed': sum(not r['ok'] and not r['diverged'] for r in out['records']),
        'saturated_chatter': sum(any(r['chatter']) for r in completed),
        'saturated': sum(any(r['saturated']) for r in completed),
        'saturated_chatter_joints': chatter_joints, 'metrics': per_metric, 'cost': cost,
        'costs': {name: [c[j] for c in out['costs']] for j, name in enumerate(joints)}}
    return result, values


def json_ready(value):
    """Return ``value`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _fmt(value):
    if value is None:
        return '—'
    if isinstance(value, float) and math.isinf(value):
        return 'inf'
    return f'{value:.4g}'


def table(report):
    """Return the Markdown tables: the counts per set, then set x joint x metric."""
    lines = [f'{report["samples"]} sampled plants (seed {report["seed"]}, drawn from '
             f'{report["plant_seed"]}); cost: Eq. 14 per joint, normalized by '
             f'{report["reference"]} on the same plant; metrics over the completed rollouts.',
             '',
             '| gains | nominal rollout | diverged | saturated chatter | saturated | failed |',
             '|---|---|---|---|---|---|']
    for s in report['sets']:
        lines.append(f'| {s["label"]} | {s["nominal_status"]} | {s["diverged"]} | '
                     f'{s["saturated_chatter"]} | {s["saturated"]} | {s["failed"]} |')
    lines += ['', 'Stability margins (docs/design.md section 10), the worst over the nominal '
              'and the sampled plants:', '',
              '| gains | joint | PM | GM | stable on every plant |', '|---|---|---|---|---|']
    for s in report['sets']:
        for joint, m in s.get('margins', {}).items():
            lines.append(f'| {s["label"]} | {joint} | {_fmt(m["pm_deg"])} deg | '
                         f'{_fmt(m["gm_db"])} dB | {"yes" if m["stable"] else "NO"} |')
    lines += ['', '| gains | joint | metric | unit | nominal | median | p90 | worst |',
              '|---|---|---|---|---|---|---|---|']
    for s in report['sets']:
        for joint in s['cost']:
            rows = [('cost (Eq. 14)', COST_UNIT, s['cost'][joint])]
            rows += [(key, UNITS[key], s['metrics'][joint][key]) for key in METRICS]
            for key, unit, stats in rows:
                lines.append(f'| {s["label"]} | {joint} | {key} | {unit} | '
                             + ' | '.join(_fmt(stats[k]) for k in STATS) + ' |')
    return '\n'.join(lines)


def markdown(report):
    """Return ``robustness.md``: the tables and the figures."""
    return '\n'.join([
        '# Robustness of the gains on sampled plants', '',
        f'Robot {report["robot"]}; sensing {report["sensing"]}. Saturated chatter: the '
        f'torque at its limit on >= {CHATTER_AT_LIMIT:.0%} of the samples and changing sign '
        f'on >= {CHATTER_FLIPS:.0%} of the steps, on some joint.', '',
        table(report), '', f'![cost]({COST_FIGURE})', '', f'![metrics]({METRICS_FIGURE})', ''])


def _boxes(ax, report, joint, values_of, title, unit, log):
    data, labels = [], []
    for s in report['sets']:
        values = np.asarray([v for v in values_of(s, joint) if v is not None], dtype=float)
        finite = values[np.isfinite(values)]
        if log:
            finite = finite[finite > 0]
        data.append(finite if finite.size else np.array([np.nan]))
        dropped = values.size - finite.size
        labels.append(os.path.basename(s['label']) + (f'\n({dropped} inf)' if dropped else ''))
    ax.boxplot(data, showfliers=True)
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7, rotation=15)
    if log:
        ax.set_yscale('log')
    ax.set_title(f'{joint}: {title}', fontsize=9)
    ax.set_ylabel(unit, fontsize=8)


def _metric_values(key):
    def values(s, joint):
        return s['samples_metrics'][joint][key]
    return values


def write_figures(report, out, sample_metrics):
    """
    Write the cost and metrics box plots (PNG, matplotlib Agg) into ``out``.

    ``sample_metrics`` is ``[{joint: {metric: [values of completed rollouts]}}]`` per set.
    """
    from matplotlib.figure import Figure

    joints = list(report['sets'][0]['cost'])
    sets = [dict(s, samples_metrics=m) for s, m in zip(report['sets'], sample_metrics)]
    view = dict(report, sets=sets)
    figure = Figure(figsize=(4.0 * len(joints), 4.0), layout='constrained')
    axes = np.atleast_1d(figure.subplots(1, len(joints)))
    for ax, joint in zip(axes, joints):
        _boxes(ax, view, joint, lambda s, j: s['costs'][j], 'Eq. 14 cost', COST_UNIT, False)
    figure.savefig(os.path.join(out, COST_FIGURE), dpi=100)
    figure = Figure(figsize=(3.2 * len(FIGURE_METRICS), 3.2 * len(joints)),
                    layout='constrained')
    axes = np.asarray(figure.subplots(len(joints), len(FIGURE_METRICS))).reshape(
        len(joints), len(FIGURE_METRICS))
    for row, joint in zip(axes, joints):
        for ax, key in zip(row, FIGURE_METRICS):
            _boxes(ax, view, joint, _metric_values(key), key, UNITS[key], True)
    figure.savefig(os.path.join(out, METRICS_FIGURE), dpi=100)
