"""
The run-level sections of ``report.md``: summary, costs, rollouts.

From a bag's run (:class:`mjopd_ros.bag.RunData` as :func:`mjopd_ros.bag.read_run`
returns it) and the report columns (:func:`mjopd_ros.report.tables.column`): the tuned
gains and whether they hit their search interval (within :data:`BOUND_TOLERANCE`
of its width from an edge, using the per-joint intervals the run's settings
record: :func:`search_intervals`), the
final cost against the reference cost, the Eq. 14 cost of every comparison
rollout, each recorded rollout once (the settings: :mod:`mjopd_ros.report.settings`).

Any serial arm: the joints are the settings' ``task.joints`` (:func:`run_joints`;
the paper's two for an older bag), in chain order, and the paper's numbers
appear only for the paper's arm (:func:`run_paper`).
"""

import math

from mjopd_ros.core.bounds import zn_bounds
from mjopd_ros.core.objective import TERM_UNITS, TERMS
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.report.claims import changes_markdown
from mjopd_ros.report.tables import (entry_gains, fmt_column, fmt_number, pair, paper_arm,
                                     per_joint, percent, robot_name, value, WHY_VALUES_DIFFER)

BOUND_TOLERANCE = 0.01
"""A gain within this fraction of its interval's width from an edge hits the bound."""


def run_joints(run):
    """Return the run's joint names in chain order: ``task.joints`` of its settings."""
    settings = run.settings if isinstance(run.settings, dict) else {}
    task = settings.get('task')
    joints = task.get('joints') if isinstance(task, dict) else None
    if isinstance(joints, (list, tuple)) and joints \
            and all(isinstance(j, str) and j for j in joints):
        return tuple(joints)
    return tuple(JOINT_NAMES)


def run_paper(run):
    """Return whether the paper's numbers apply to the run (the paper's arm)."""
    return paper_arm(run_joints(run), robot_name(run.settings))


def tuned_gains(run):
    """Return ``({joint: (kp, kd)}, source)`` of the run's tuned gains (empty if unknown)."""
    joints = run_joints(run)
    entry = run.rollout('mj-opd')
    if entry is not None:
        return entry_gains(entry, joints), 'the mj-opd rollout'
    for state in reversed(run.checkpoints):
        tuned = state.get('tuned') if isinstance(state, dict) else None
        if tuned:
            return ({name: pair(tuned[name]) for name in joints if name in tuned},
                    'the last checkpoint')
    return {}, None


def tuning_settings(run):
    """Return the run's GA settings dict (``tuning``, else ``tuner``; {} if neither)."""
    for key in ('tuning', 'tuner'):
        value = run.settings.get(key)
        if isinstance(value, dict):
            return value
    return {}


def search_box(run):
    """Return ``{'kp': (lo, hi), 'kd': (lo, hi)}`` of the run's settings (missing: absent)."""
    settings = tuning_settings(run)
    box = {}
    for key in ('kp', 'kd'):
        bounds = settings.get(f'{key}_bounds')
        if isinstance(bounds, (list, tuple)) and len(bounds) == 2 \
                and all(isinstance(b, (int, float)) for b in bounds) and bounds[1] > bounds[0]:
            box[key] = (float(bounds[0]), float(bounds[1]))
    return box


def _interval(value):
    if isinstance(value, (list, tuple)) and len(value) == 2 \
            and all(_number(b, None) is not None for b in value) and value[1] > value[0]:
        return (float(value[0]), float(value[1]))
    return None


def _per_joint(entry, joints):
    """Return ``{joint: {'kp', 'kd'}}`` of a ``SearchBounds.as_dict()`` entry (None if not)."""
    if not isinstance(entry, dict):
        return None
    out = {}
    for joint in joints:
        item = entry.get(joint)
        if not isinstance(item, dict):
            return None
        kp, kd = _interval(item.get('p')), _interval(item.get('d'))
        if kp is None or kd is None:
            return None
        out[joint] = {'kp': kp, 'kd': kd}
    return out


def _zn_of(run):
    for state in reversed(run.checkpoints):
        if isinstance(state, dict) and isinstance(state.get('zn'), dict):
            return state['zn']
    status = run.status if isinstance(run.status, dict) else {}
    return status.get('zn') if isinstance(status.get('zn'), dict) else None


def search_intervals(run):
    """
    Return ``({joint: {'kp': (lo, hi), 'kd': (lo, hi)}}, kind)`` the run searched.

    From the final status' ``bounds`` (per joint: the intervals searched, known once
    the tuner computed them, e.g. from ZN or the margins), else the settings' (what the
    run started with), else
    (``bounds: zn`` from our ZN) the recorded ZN gains times the factors, else the
    ``tuning`` settings' ``bounds`` or ``kp_bounds``/``kd_bounds`` box; ``({}, None)``
    when none is recorded.
    """
    joints = run_joints(run)
    entry = run.settings.get('bounds')
    status = run.status if isinstance(run.status, dict) else {}
    for candidate in (status.get('bounds'), entry):
        intervals = _per_joint(candidate, joints)
        if intervals is not None:
            return intervals, candidate.get('kind', 'fixed')
    if isinstance(entry, dict) and entry.get('zn_source') == 'ours':
        zn = _zn_of(run)
        factors = [_interval(entry.get(k)) or (0.0, -1.0) for k in ('kp_factors', 'kd_factors')]
        try:
            bounds = zn_bounds([zn[j]['kp'] for j in joints],
                               [zn[j]['kd'] for j in joints], *factors)
        except (KeyError, TypeError, ValueError):
            return {}, None
        return _per_joint({j: {'p': list(bounds.kp[i]), 'd': list(bounds.kd[i])}
                           for i, j in enumerate(joints)}, joints), 'zn'
    tuning = tuning_settings(run).get('bounds')
    if isinstance(tuning, dict):
        kp, kd = tuning.get('kp'), tuning.get('kd')
        if isinstance(kp, list) and isinstance(kd, list) and len(kp) == len(kd) == len(joints):
            intervals = _per_joint({j: {'p': kp[i], 'd': kd[i]} for i, j in enumerate(joints)},
                                   joints)
            if intervals is not None:
                return intervals, tuning.get('kind', 'fixed')
    box = search_box(run)
    if 'kp' in box and 'kd' in box:
        return {joint: dict(box) for joint in joints}, 'fixed'
    return {}, None


def bound_hits(kp, kd, box):
    """Return texts like 'Kp at the upper bound 10000' for gains within 1 % of an edge."""
    hits = []
    for name, gain, key in (('Kp', kp, 'kp'), ('Kd', kd, 'kd')):
        if key not in box:
            continue
        lo, hi = box[key]
        margin = BOUND_TOLERANCE * (hi - lo)
        if gain >= hi - margin:
            hits.append(f'{name} at the upper bound {hi:g}')
        elif gain <= lo + margin:
            hits.append(f'{name} at the lower bound {lo:g}')
    return hits


def objective_of(run):
    """Return ``(weights {term: w}, reference terms {term: [per joint]} or None)`` of a run."""
    settings = tuning_settings(run)
    w = settings.get('weights')
    w = w if isinstance(w, dict) else {}
    names = {'E': 'alpha', 'J': 'beta', 'T': 'gamma', 'dT': 'delta'}
    defaults = {'E': 10.0, 'J': 0.01, 'T': 0.1, 'dT': 1.0}
    weights = {t: _number(w.get(names[t], settings.get(f'weights.{names[t]}')), defaults[t])
               for t in TERMS}
    reference = None
    if settings.get('normalization', 'reference') == 'reference':
        for state in reversed(run.checkpoints):
            if isinstance(state, dict) and isinstance(state.get('reference_terms'), dict):
                reference = state['reference_terms']
                break
    return weights, reference


def rollout_cost(values, joint, objective, joints=None):
    """
    Return the Eq. 14 cost L of one joint of a measured rollout (None if unknown).

    Parameters
    ----------
    values : dict
        The rollout's metrics, ``{joint: {..., 'cost_terms': {term: value}}}``.
    joint : str
        The joint.
    objective : tuple
        :func:`objective_of`: the reference terms are lists in joint order (or
        ``{joint: value}`` dicts).
    joints : sequence of str, optional
        The joint order of the reference lists (default: the metrics' keys).

    """
    weights, reference = objective
    joints = list(values) if joints is None else list(joints)
    raw = values[joint]['cost_terms']
    try:
        j = joints.index(joint)
        return sum(weights[t] * raw[t] / (_reference_of(reference[t], joint, j)
                                          if reference else 1.0) for t in TERMS)
    except (KeyError, IndexError, TypeError, ValueError, ZeroDivisionError):
        return None


def _reference_of(terms, joint, j):
    return terms[joint] if isinstance(terms, dict) else terms[j]


def final_costs(run):
    """Return ``{joint: best cost of the last generation}`` from progress or the checkpoint."""
    joints = run_joints(run)
    out = {}
    for entry in run.progress:
        if entry.get('joint') in joints:
            out[entry['joint']] = _number(entry.get('best_cost'), math.nan)
    for state in run.checkpoints[-1:]:
        results = state.get('results') if isinstance(state, dict) else None
        for joint, result in (results.items() if isinstance(results, dict) else ()):
            if joint in joints and isinstance(result, dict) and 'fun' in result:
                out.setdefault(joint, _number(result['fun'], math.nan))
    return out


def _number(value, default):
    """Return ``value`` as a float if it is a number (not a bool), else ``default``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return default


def reference_costs(run, columns):
    """Return ``{joint: cost of the initial gains}`` (the GA's starting point, Eq. 14)."""
    joints = run_joints(run)
    weights, reference = objective_of(run)
    if reference is not None:  # Normalized by itself: every term is 1.
        return {joint: sum(weights.values()) for joint in joints}
    settings = tuning_settings(run)
    initial = tuple(_gains_in(settings.get(key), joints) for key in ('initial_kp', 'initial_kd'))
    for c in columns:
        if (tuple(c['kp']), tuple(c['kd'])) == initial:
            return {joint: rollout_cost(c['metrics'], joint, (weights, None))
                    for joint in joints}
    return {}


def _gains_in(values, joints):
    """Return gains (a list in joint order or ``{joint: gain}``) as a tuple, else None."""
    if isinstance(values, dict) and all(j in values for j in joints):
        return per_joint(values, joints)
    return tuple(values) if isinstance(values, list) else None


def _fmt(value):
    if value is None or not isinstance(value, (int, float)):
        return '-'
    return f'{value:.6g}'


def _gains_lines(run):
    gains, source = tuned_gains(run)
    if not gains:
        return ['No tuned gains recorded (no mj-opd rollout, no checkpoint).', '']
    intervals, kind = search_intervals(run)
    where = ''
    if intervals:
        where = (f' Search intervals ({kind}): '
                 + '; '.join(f'{joint} Kp in [{b["kp"][0]:.6g}, {b["kp"][1]:.6g}], Kd in '
                             f'[{b["kd"][0]:.6g}, {b["kd"][1]:.6g}]'
                             for joint, b in intervals.items())
                 + '; a bound is hit within 1 % of the width from an edge.')
    lines = [f'MJ-OPD gains from {source}.{where}', '',
             '| joint | Kp (N m/rad) | Kd (N m s/rad) | bound hit |', '|---|---|---|---|']
    hit_any = []
    for joint, (kp, kd) in gains.items():
        hits = bound_hits(kp, kd, intervals.get(joint, {}))
        hit_any += [f'{joint} {h}' for h in hits]
        lines.append(f'| {joint} | {_fmt(kp)} | {_fmt(kd)} | {", ".join(hits) or "no"} |')
    if hit_any:
        how = ('widen the tuner parameters `kp_factors` / `kd_factors`' if kind == 'zn' else
               "the box is the paper's (0 < Kp < 1e4, 0 < Kd < 1e3) by default; widen the "
               'tuner parameters `kp_bounds` / `kd_bounds`, or search multiples of the ZN '
               'gains (`bounds: zn`)')
        lines += ['', '**The GA stopped at the edge of its search interval** '
                  f'({"; ".join(hit_any)}): the optimum of Eq. 14 may lie outside it; '
                  f'{how} to look further (cost_landscape.png shows the cost over it).']
    return lines + ['']


def initial_gains_name(run):
    """
    Return what a run's initial gains (the GA's start, the reference rollout) are.

    As the tuner chooses them: on a URDF robot or with a PID controller, our ZN gains
    unless gains were given (the tuner records ones, ``initial_kp = [1, ...]``, until
    its ZN phase); else the preset by name (``zn-pd-paper``: the paper's ZN-PD gains) or
    the given gains.
    """
    status = getattr(run, 'status', None)
    status = status if isinstance(status, dict) else {}
    if isinstance(status.get('reference'), dict) and status['reference']:
        from mjopd_ros.report.deployable import reference_name
        return reference_name(status['reference'])
    tuner = run.settings.get('tuner') or {}
    kp = tuner.get('initial_kp') or tuning_settings(run).get('initial_kp') or []
    placeholder = bool(kp) and all(v == 1.0 for v in kp)
    pid = tuning_settings(run).get('controller') == 'pid'
    if (pid or not run_paper(run)) and \
            (placeholder or not kp):
        return 'our ZN gains'
    preset = tuner.get('initial_gains')
    if preset == 'zn-pd-paper':
        return "the paper's ZN-PD gains, zn-pd-paper"
    if isinstance(preset, str) and preset:
        return preset
    return 'the given gains'


def _cost_lines(run, columns):
    checked = (run.status or {}).get('final') if isinstance(run.status, dict) else None
    final = checked['cost'] if checked else final_costs(run)
    ref = checked['reference_cost'] if checked else reference_costs(run, columns)
    if not final:
        return []
    settings = tuning_settings(run)
    what = ('of the final set, all joints together (the final check)' if checked
            else 'best of the last generation')
    lines = [f'Cost L of Eq. 14 (normalization {settings.get("normalization", "?")}), '
             f'{what}, against the reference: the initial gains '
             f'({initial_gains_name(run)}), where the GA starts.', '',
             f'| joint | reference cost | {"final" if checked else "final best"} cost | change |',
             '|---|---|---|---|']
    for joint in run_joints(run):
        if joint in final:
            r = ref.get(joint)
            change = percent(final[joint] / r) if r else '-'
            lines.append(f'| {joint} | {fmt_number(r)} | {fmt_number(final[joint])} | '
                         f'{change} |')
    from mjopd_ros.report.deployable import summary_flag
    return lines + [''] + summary_flag(checked)


def _notes(run, columns):
    by_role = {c['role']: c for c in columns}
    joints = run_joints(run)
    notes = []
    intervals, _ = search_intervals(run)
    zn, tuned = by_role.get('zn-pd'), by_role.get('mj-opd')
    if zn is not None and intervals:
        outside = [f'{joint} {name} {fmt_number(value(zn, key, joint))}'
                   for joint in joints for name, key in (('Kp', 'kp'), ('Kd', 'kd'))
                   if joint in intervals and not intervals[joint][key][0]
                   <= value(zn, key, joint) <= intervals[joint][key][1]]
        if outside:
            text = f'Our ZN gains lie outside the search intervals ({", ".join(outside)}).'
            better = [] if tuned is None else [
                j for j in joints
                if zn['metrics'][j]['pos_err_rms'] < tuned['metrics'][j]['pos_err_rms']]
            if better:
                text += (f' They track the position better than the tuned gains on '
                         f'{_and(better)} (position RMS '
                         + ', '.join(f'{fmt_number(zn["metrics"][j]["pos_err_rms"], 3)} '
                                     f'against {fmt_number(tuned["metrics"][j]["pos_err_rms"], 3)}'
                                     for j in better)
                         + ' rad): Eq. 14 also weighs jerk, torque and torque change, and '
                         'the intervals keep the GA away from such gains.')
            notes.append(text)
    paper_mj = by_role.get('mj-opd-paper')
    task = run.settings.get('task')
    robot = task.get('robot') if isinstance(task, dict) else None
    limits = robot.get('torque_limits') if isinstance(robot, dict) else None
    if paper_mj is not None and isinstance(limits, list) and len(limits) == len(joints) \
            and all(_number(x, None) is not None for x in limits):
        pinned = [f'{joint} ({fmt_number(limits[j])} N m)' for j, joint in enumerate(joints)
                  if paper_mj['metrics'][joint]['torque_max'] >= 0.999 * limits[j]]
        if pinned:
            notes.append("The paper's MJ-OPD gains drive the torque to its limit on "
                         f'{", ".join(pinned)} on this plant (jerk max '
                         + ', '.join(fmt_number(paper_mj['metrics'][j]['jerk_max'])
                                     for j in joints)
                         + ' rad/s^3): the loop chatters (see docs/design.md of the package).')
    return [f'- {n}' for n in notes] + ([''] if notes else [])


def _and(names):
    """Return 'a', 'a and b', 'a, b and c'."""
    return ' and '.join([', '.join(names[:-1]), names[-1]] if len(names) > 2 else names)


def summary_markdown(run, columns):
    """Return the lines of the report's Summary section (the paper's only for its arm)."""
    paper = run_paper(run)
    lines = ['## Summary', ''] + _gains_lines(run) + _cost_lines(run, columns)
    lines += changes_markdown(columns, run_joints(run), paper)
    if columns and paper:
        lines += ['', WHY_VALUES_DIFFER, '']
    elif columns:
        lines += ['']
    return lines + _notes(run, columns)


def costs_markdown(run, columns):
    """Return the lines of the 'Eq. 14 cost' table: L and its raw terms per rollout."""
    if not columns:
        return []
    objective = objective_of(run)
    norm = "each term divided by the reference rollout's" if objective[1] else 'raw terms'
    lines = ['### Cost of each rollout (Eq. 14)', '',
             f"L = alpha E' + beta J' + gamma T' + delta dT' ({norm}; weights "
             + ', '.join(f'{t} {w:g}' for t, w in objective[0].items())
             + '). J and T equal the totals of Tables III and V.', '',
             '| quantity | unit | joint | ' + ' | '.join(c['label'] for c in columns) + ' |',
             '|' + '---|' * (3 + len(columns))]
    for name, unit, get in [('L', 'normalized' if objective[1] else 'mixed',
                             lambda c, j: rollout_cost(c['metrics'], j, objective))] + [
            (t, TERM_UNITS[t], lambda c, j, t=t: c['metrics'][j]['cost_terms'][t])
            for t in TERMS]:
        for joint in run_joints(run):
            cells = fmt_column([get(c, joint) for c in columns])
            lines.append(f'| {name} | {unit} | {joint} | ' + ' | '.join(cells) + ' |')
    return lines + ['']


def unique_rollouts(run):
    """Return ``[(labels, entry)]``: rollouts recorded on the same window listed once."""
    groups = {}
    for entry in run.rollouts:
        key = (entry['namespace'], entry['start_ns'], entry['end_ns'])
        groups.setdefault(key, ([], entry))[0].append(entry['label'])
    return list(groups.values())


def rollouts_lines(run):
    """Return the lines of the Rollouts section: each recorded rollout once."""
    unique = unique_rollouts(run)
    joints = run_joints(run)
    reference = sum(1 for c in run.candidates if c.get('joint') not in joints)
    ga = tuning_settings(run)
    m, n = ga.get('population'), ga.get('generations')
    per_joint = (f' = {m} + {n - 1} x {m - 1} = {m + (n - 1) * (m - 1)}'
                 if isinstance(m, int) and isinstance(n, int) else '')
    lines = ['## Rollouts', '',
             f'{len(unique)} recorded rollouts ({len(run.rollouts)} labels). A generation '
             'whose best is the elite kept from the generation before (not re-evaluated) '
             'labels the same recorded rollout again; such labels share a row. '
             f'Candidates: {len(run.candidates)} recorded = '
             f'{len(run.candidates) - reference} GA evaluations + {reference} reference '
             'rollout(s) of the initial gains (normalization reference); the elite of '
             'each generation keeps its cost, so a joint costs M + (N - 1)(M - 1)'
             f'{per_joint} evaluations.']
    pid = any(entry.get('ki') is not None for _, entry in unique)
    sampled = any(entry.get('plant') is not None for _, entry in unique)
    if sampled:
        lines[-1] += (" Robust tuning: a candidate's cost aggregates its rollouts on the "
                      'sampled plants; the recorded best of a generation is its rollout on '
                      'the plant in the plant column (the others are not recorded).')
    extra = (['Ki'] if pid else []) + (['plant'] if sampled else [])
    columns = ['labels', 'namespace', 'start (s)', 'samples', 'status', 'Kp', 'Kd', *extra,
               'executed_trajectory']
    lines += ['', '| ' + ' | '.join(columns) + ' |', '|' + '---|' * len(columns)]
    for labels, entry in unique:
        cells = [', '.join(labels), entry['namespace'] or '/', f'{entry["start_ns"] / 1e9:.3f}',
                 str(entry['samples']), entry['status'], _fmt_gains(entry['kp'], joints),
                 _fmt_gains(entry['kd'], joints)]
        if pid:
            cells.append(_fmt_gains(entry.get('ki'), joints) if entry.get('ki') else '-')
        if sampled:
            plant = entry.get('plant')
            cells.append('nominal' if plant is None else f'sampled {plant}')
        lines.append('| ' + ' | '.join(cells + [str(entry['executed'])]) + ' |')
    return lines + ['']


def _fmt_gains(values, joints):
    """Return gains (a list in joint order or ``{joint: gain}``) comma-separated."""
    values = [values.get(j) for j in joints] if isinstance(values, dict) else values or ()
    return ', '.join(_fmt(v) for v in values)


def landscape_data(run, columns):
    """Return what :func:`mjopd_ros.report.figures.landscape_figure` draws for each joint."""
    joints = run_joints(run)
    marks = {}
    for c in columns:
        marks[c['label']] = {j: (value(c, 'kp', j), value(c, 'kd', j))
                             for j in joints if j in c.get('joints', joints)}
    return {'candidates': [c for c in run.candidates if c.get('joint') in joints],
            'box': search_intervals(run)[0], 'marks': marks, 'joints': joints}
