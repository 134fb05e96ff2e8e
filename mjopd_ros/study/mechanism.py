"""
Why a claim fails: measured mechanisms, by rollouts of the default task.

For each claim that fails at the default reading (1 ms, fixed box,
reference normalization, or the grid's first reading) the study measures:

* **The jerk floor** (``jerk_max`` claims). The MJ trajectory's jerk is
  largest at its ends, ``|j_des| = 60 |qf - q0| / T^3`` at t0 and tf. A
  controller that tracks the desired jerk has a peak jerk of at least about
  that, so ``max|j_des| / (ZN-PD peak jerk)`` bounds the ratio from below.
  If ZN-PD itself already tracks the desired peak (our plant), the ratio can
  not reach the paper's, whose ZN-PD peaks are several times the desired one.
* **The sampled loop's stability limit** on joint2's Kd: the largest Kd, at
  a fixed joint2 Kp (joint1 on the paper's ZN-PD gains), for which the
  rollout neither diverges nor chatters at the torque limit (at least
  :data:`CHATTER_SAMPLES` samples with the torque saturated and of the
  opposite sign to the previous sample), found by bisection to
  :data:`TOLERANCE` relative width; beside the estimate ``2 M22 / dt`` of a
  velocity loop through a zero-order hold (pole ``1 - Kd dt / M22`` at -1).
* **Joint2's peak jerk and Eq. 14 cost against Kd** at the GA's joint2 Kp
  (median over seeds), each control period, Kd from :data:`SCAN_LOW` to the
  limit: the best ratio any Kd gives, and how little the cost the GA
  minimizes tells the Kds apart.

Other failing claims get their measured ratios and bound hits, without a
dedicated analysis.
"""

from dataclasses import replace
import math

from mjopd_ros.core.chain_rollout import mass_matrix
from mjopd_ros.core.gains import preset
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.objective import Objective
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.sensing import preset as sensing_preset
from mjopd_ros.study.paper import CLAIMS, PAPER_RATIOS, PAPER_VALUES
from mjopd_ros.study.run import chatter, key_sensing, zn_key
import numpy as np

FIGURE = 'study_mechanism.png'
CHATTER_SAMPLES = 3
TOLERANCE = 0.01
KD_CEILING = 1e6
SCAN_POINTS = 24
SCAN_LOW = 10.0
DEFAULT_READING = {'control_period': 0.001, 'bounds': 'fixed', 'normalization': 'reference'}


def unstable(task, kp, kd, joint=1):
    """Return True when a rollout diverges or chatters at the joint's torque limit."""
    record = simulate(task, kp, kd)
    if not record.ok:
        return True
    return chatter(record, task.robot.torque_limits)[joint] >= CHATTER_SAMPLES


def _gains(kp2, kd2):
    kp, kd = preset('zn-pd-paper')
    return (kp[0], float(kp2)), (kd[0], float(kd2))


def largest_stable_kd(task, kp2, tolerance=TOLERANCE):
    """
    Return the largest stable joint2 Kd at joint2 Kp ``kp2`` (bisection), NaN if none.

    Kd = 0 must be stable; the bracket doubles from 100 up to
    :data:`KD_CEILING` until a Kd is unstable (inf if none is).
    """
    if unstable(task, *_gains(kp2, 0.0)):
        return math.nan
    low, high = 0.0, 100.0
    while not unstable(task, *_gains(kp2, high)):
        low, high = high, 2.0 * high
        if high > KD_CEILING:
            return math.inf
    while high - low > tolerance * high:
        mid = 0.5 * (low + high)
        if unstable(task, *_gains(kp2, mid)):
            high = mid
        else:
            low = mid
    return low


def _objective(task, normalization):
    if normalization == 'none':
        return Objective(None, 'none')
    return Objective.from_reference_record(simulate(task, *preset('zn-pd-paper')))


def jerk_floor(task, zn_metrics):
    """Return ``{joint: max|j_des| / ZN-PD peak jerk}`` on ``task``."""
    desired = np.max(np.abs(task.trajectory.jerk), axis=0)
    return {name: float(desired[j] / zn_metrics[name]['jerk_max'])
            for j, name in enumerate(JOINT_NAMES)}


def default_reading(data):
    """Return the index of the default reading in ``data['readings']`` (0 if absent)."""
    for i, r in enumerate(data['readings']):
        if all(r[k] == v for k, v in DEFAULT_READING.items()) \
                and r.get('sensing', 'ideal') == 'ideal':
            return i
    return 0


def explain(base_task, data, details, index=None):
    """
    Measure the mechanisms of the claims failing at the default reading (or ``index``).

    Returns
    -------
    dict or None
        ``reading``, ``failing`` claims, per control period ``periods``:
        ``{control_period, substeps, floor, zn_over_desired, kd_limit
        {kp: Kd}, kd_estimate, scan {kd, ratio}}``, and ``kp2`` (the Kps
        tried); None without readings.

    """
    if not data['readings']:
        return None
    default = default_reading(data)
    index = default if index is None else int(index)
    reading = data['readings'][index]
    failing = [c for c in CLAIMS if not reading['verdicts'][c]]
    gains = [g['joint2']['p'] for g in reading['gains']]
    kp_ga = float(np.median(gains))
    kp_paper = preset('mj-opd-paper')[0][1]
    kp2 = sorted({kp_ga, kp_paper})
    m22 = float(mass_matrix(base_task.robot, base_task.start)[1, 1])  # M22: constant here
    periods = []
    sensing = reading.get('sensing', 'ideal')
    zn = {key[:2]: value for key, value in details['zn'].items()
          if key_sensing(key) == sensing}  # The reading's plant only.
    for (dt, substeps), (zn_metrics, _) in sorted(zn.items(), reverse=True):
        task = replace(base_task, control_period=dt, substeps=substeps,
                       sensing=sensing_preset(sensing, base_task.robot.name))
        desired = np.max(np.abs(task.trajectory.jerk), axis=0)
        limits = {kp: largest_stable_kd(task, kp) for kp in kp2}
        top = limits[kp_ga] if math.isfinite(limits[kp_ga]) else 2e3
        kds = np.geomspace(SCAN_LOW, max(top, 2.0 * SCAN_LOW), SCAN_POINTS)
        zn_jerk = zn_metrics['joint2']['jerk_max']
        objective = _objective(task, reading['normalization'])
        scan = []
        for kd in kds:
            record = simulate(task, *_gains(kp_ga, kd))
            ratio = metrics(record)['joint2']['jerk_max'] / zn_jerk if record.ok else math.nan
            scan.append((float(kd), float(ratio), objective.evaluate(record, 1).cost))
        periods.append({
            'control_period': dt, 'substeps': substeps, 'floor': jerk_floor(task, zn_metrics),
            'zn_over_desired': {n: float(zn_metrics[n]['jerk_max'] / desired[j])
                                for j, n in enumerate(JOINT_NAMES)},
            'kd_limit': limits, 'kd_estimate': 2.0 * m22 / dt, 'scan': scan})
    zn_jerk = details['zn'][zn_key(reading['control_period'], reading['substeps'], sensing)][0]
    seed_ratios = [run['metrics']['joint2']['jerk_max'] / zn_jerk['joint2']['jerk_max']
                   if run['metrics'] else math.nan for run in details['runs'][index]]
    return {'reading': reading, 'default': index == default, 'failing': failing,
            'seed_ratios': seed_ratios, 'kp2': kp2,
            'kp_ga': kp_ga, 'kp_paper': kp_paper, 'periods': periods,
            'paper_zn_over_desired': _paper_zn_over_desired(base_task)}


def _paper_zn_over_desired(base_task):
    desired = np.max(np.abs(base_task.trajectory.jerk), axis=0)
    return {n: float(PAPER_VALUES['jerk_max'][n][0] / desired[j])
            for j, n in enumerate(JOINT_NAMES)}


def markdown(result):
    """Return the 'Why a claim fails' section of the report ('' for None)."""
    if result is None:
        return ''
    r = result['reading']
    label = f'{r["control_period"] * 1e3:g} ms, {r["bounds"]}, {r["normalization"]}'
    which = 'the default reading' if result.get('default', True) else 'the reading'
    lines = ['## Why a claim fails', '',
             f'At {which} ({label}) failing: '
             + (', '.join(result['failing']) or 'none') + '.', '']
    p = result['periods']
    for claim in result['failing']:
        metric, joint = claim.split('.')
        ours = r['ratios'][claim]
        lines.append(f'### {claim}: ours {ours["median"]:.3g} (seeds {ours["min"]:.3g} to '
                     f'{ours["max"]:.3g}), paper {PAPER_RATIOS[claim]:.3g}')
        lines.append('')
        if metric == 'jerk_max':
            lines.append(
                'The jerk floor: the desired jerk peaks at the ends of the trajectory, and '
                'ZN-PD already tracks that peak on our plant (its peak jerk is '
                + ', '.join(f'{q["zn_over_desired"][joint]:.3f}' for q in p)
                + ' x the desired at control periods '
                + ', '.join(f'{q["control_period"] * 1e3:g}' for q in p)
                + ' ms), so a tracking controller cannot go below '
                + ', '.join(f'{q["floor"][joint]:.3f}' for q in p)
                + " x ZN-PD. The paper's ZN-PD peak is "
                f'{result["paper_zn_over_desired"][joint]:.2f} x the desired peak of this task '
                f'({PAPER_VALUES["jerk_max"][joint][0]} rad/s^3): its ZN-PD oscillated, '
                'ours does not.')
            lines.append('')
            if joint == 'joint2':
                lines += _joint2_text(result, p)
        else:
            hits = [h for h in r['at_bound'] if h['joint'] == joint]
            lines.append(f'No dedicated analysis; bound hits of {joint}: '
                         + (', '.join(f'K{h["gain"]} {h["bound"]} (seed {h["seed"]})'
                                      for h in hits) or 'none') + '.')
            lines.append('')
    kps = result['kp2']
    lines += ['Largest stable joint2 Kd (bisection on divergence or chatter at the torque '
              "limit; joint1 on the paper's ZN-PD gains):", '',
              '| control period | ' + ' | '.join(f'Kp2 = {kp:.6g}' for kp in kps)
              + ' | 2 M22 / dt |', '|' + '---|' * (len(kps) + 2)]
    for q in p:
        lines.append(f'| {q["control_period"] * 1e3:g} ms | '
                     + ' | '.join(f'{q["kd_limit"][kp]:.4g}' for kp in kps)
                     + f' | {q["kd_estimate"]:.4g} |')
    lines += ['', f'The paper\'s joint2 Kd ({preset("mj-opd-paper")[1][1]}) is above the '
              'limit wherever the limit is smaller: there its gains chatter at the torque '
              'limit.', '', f'![mechanism]({FIGURE})']
    return '\n'.join(lines)


def _joint2_text(result, periods):
    best = ', '.join(f'{q["control_period"] * 1e3:g} ms: '
                     f'{min(v for _, v, _ in q["scan"] if math.isfinite(v)):.3f}'
                     for q in periods)
    r = result['reading']
    kds = [g['joint2']['d'] for g in r['gains']]
    lines = [f'The sampled loop: at the GA\'s joint2 Kp ({result["kp_ga"]:.4g}, median over '
             f'seeds), the best peak-jerk ratio a Kd between {SCAN_LOW:g} and the stability '
             f"limit gives is {best}. The GA's joint2 Kd at this reading spans "
             f'{min(kds):.4g} to {max(kds):.4g} over the seeds.']
    q = next((q for q in periods if q['control_period'] == r['control_period']), None)
    if q is not None:
        inside = [(kd, ratio, cost) for kd, ratio, cost in q['scan']
                  if min(kds) <= kd <= max(kds) and math.isfinite(cost)]
        if inside:
            ratios = [v for _, v, _ in inside]
            costs = [c for _, _, c in inside]
            lines[0] += (f' Over that span the peak-jerk ratio goes from {min(ratios):.3f} to '
                         f"{max(ratios):.3f} while joint2's Eq. 14 cost changes by only "
                         f'{100 * (max(costs) - min(costs)) / min(costs):.2g} %: the cost '
                         'does not see the peak, so the seeds land on either side of it.')
    limit = q['kd_limit'][result['kp_ga']] if q is not None else math.nan
    lines[0] += (f' The Kd the loop tolerates at this control period is {limit:.4g} '
                 '(table): the damping the GA may use is capped by the sampling.')
    return lines + ['']


CURVES = (
    {'color': 'tab:blue', 'linestyle': '-', 'linewidth': 3.0, 'marker': 'o', 'markersize': 8,
     'alpha': 0.55},
    {'color': 'tab:orange', 'linestyle': '--', 'linewidth': 1.6, 'marker': 's',
     'markersize': 4},
    {'color': 'tab:green', 'linestyle': ':', 'linewidth': 1.6, 'marker': '^', 'markersize': 4},
)
"""Styles of the study's overlaid curves: wide and pale under narrow and dashed, so
curves that coincide (the stability limit at two Kp2) both show."""
SAME = 0.01
"""Curves within this relative difference at every point are said to coincide."""


def _same_as(curves, key):
    """Return ' (= Kp2 K)' when the curve of ``key`` coincides with an earlier one."""
    for other, ys in curves.items():
        if other == key:
            return ''
        if all(abs(a - b) <= SAME * max(abs(a), abs(b)) for a, b in zip(ys, curves[key])):
            return f', the same as Kp2 = {other:.5g} within {SAME:.0%}'
    return ''


def write_figure(result, path):
    """Write the stability limit and the peak-jerk scan to ``path`` (PNG); return the figure."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11.0, 4.2), layout='constrained')
    left, right = figure.subplots(1, 2)
    p = result['periods']
    dts = [q['control_period'] * 1e3 for q in p]
    limits = {kp: [q['kd_limit'][kp] for q in p] for kp in result['kp2']}
    for i, (kp, ys) in enumerate(limits.items()):  # Curves that coincide stay apart.
        left.plot(dts, ys, label=f'measured, Kp2 = {kp:.5g}' + _same_as(limits, kp),
                  **CURVES[i % len(CURVES)])
    left.plot(dts, [q['kd_estimate'] for q in p], 'k--', label='2 M22 / dt')
    left.axhline(preset('mj-opd-paper')[1][1], color='tab:red', linestyle=':',
                 label='paper MJ-OPD Kd2')
    left.set_xscale('log')
    left.set_yscale('log')
    left.set_xlabel('control period (ms)')
    left.set_ylabel('largest stable joint2 Kd (N m s/rad)')
    left.set_title('Stability limit of the sampled joint2 loop')
    left.legend(fontsize=8)
    for i, q in enumerate(p):
        kd, ratio, _ = zip(*q['scan'])
        style = dict(CURVES[i % len(CURVES)], marker=None)
        right.plot(kd, ratio, label=f'{q["control_period"] * 1e3:g} ms', **style)
    r = result['reading']
    right.plot([g['joint2']['d'] for g in r['gains']], result['seed_ratios'], 'kx',
               label=f'GA seeds at {r["control_period"] * 1e3:g} ms (own gains)')
    right.axhline(0.95, color='gray', linestyle='--', label='verdict threshold 0.95')
    right.axhline(PAPER_RATIOS['jerk_max.joint2'], color='tab:red', linestyle=':',
                  label='paper')
    right.set_xscale('log')
    right.set_yscale('log')
    right.set_ylim(0.2, 10.0)
    right.set_xlabel('joint2 Kd (N m s/rad)')
    right.set_ylabel('joint2 peak jerk / ZN-PD')
    right.set_title(f'joint2 peak jerk at Kp2 = {result["kp_ga"]:.5g}')
    right.legend(fontsize=8)
    figure.savefig(path, dpi=100)
    return figure
