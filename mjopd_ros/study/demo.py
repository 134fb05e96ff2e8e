"""
The demo's reproduction study: a small in-process study, the reading of the graph run.

``mjopd demo`` first runs the study (:func:`mjopd_ros.study.run.run_study`) on
:data:`SEEDS` over :data:`PERIODS` x both kinds of search interval x both
normalizations (it includes the default reading, 1 ms / fixed / reference, and
the study's best, 1 ms / zn / reference); then it runs its graph GA at the
reading where the most claims hold (:func:`choose_reading`) if the graph can
tune it within :data:`TUNING_BUDGET_S`, estimated by :func:`graph_tuning_seconds`
from the samples per rollout, the measured cost of a graph control step
(:data:`COMPOSED_STEP_S`, :data:`STEP_S` with ``--no-compose``) and the per-rollout
overhead (:data:`COMPOSED_OVERHEAD_S`, :data:`OVERHEAD_S`); otherwise at
the best reading at 1 ms, saying by how much the best would exceed the budget.
:func:`reproduction_section` is the "Reproduction" section of the demo's
report.md.
"""

import math

from mjopd_ros.study import mechanism, report
from mjopd_ros.study.grid import readings, substeps_for
from mjopd_ros.study.paper import CLAIMS, PAPER_RATIOS, ratios, verdict

SEEDS = (0, 1)
"""GA seeds of the demo's study (``mjopd study`` runs 5)."""
PERIODS = (0.001, 0.0005, 0.0002)
"""Control periods of the demo's study (s)."""
TUNING_BUDGET_S = 360.0
"""Wall seconds of graph tuning the demo allows its reading."""
STEP_S = 0.41e-3
"""Wall seconds per graph control step with one process per node (``--no-compose``):
plant -> controller -> plant over DDS, two workers busy. Measured by ``make demo`` on
this 2-core machine (README, Measured)."""
OVERHEAD_S = 0.15
"""Wall seconds per graph rollout outside the step loop (gains, reset, plan, result),
one process per node."""
COMPOSED_STEP_S = 0.029e-3
"""As :data:`STEP_S` for composed workers (the default): fitted to the paper's GA through
two composed graphs at 1 ms (31 s) and at 0.2 ms (100 s) on this machine, idle (README,
Measured)."""
COMPOSED_OVERHEAD_S = 0.035
"""As :data:`OVERHEAD_S` for composed workers."""
ZN_ROLLOUTS = 34
"""Rollouts of our ZN experiment (both joints; 33 at 1 ms on the default task)."""
DEFAULT_PERIOD = 0.001


def demo_grid(periods=PERIODS):
    """Return the readings of the demo's study."""
    return readings(periods)


def graph_rollouts(population, generations, compare=True):
    """Return the graph rollouts of one GA run: reference, 2 joints, best re-runs, compare."""
    per_joint = population + (generations - 1) * (population - 1)
    return 1 + 2 * per_joint + 2 * generations + (4 if compare else 0)


def graph_tuning_seconds(control_period, *, duration=2.0, population=20, generations=15,
                         workers=2, zn_duration=1.0, compose=True, step_s=None,
                         overhead_s=None):
    """
    Return the estimated wall seconds of the demo's tuner on ``workers`` graphs.

    Rollouts x (samples per rollout x seconds per control step + per-rollout
    overhead) / workers, for the GA (:func:`graph_rollouts`) and our ZN
    (:data:`ZN_ROLLOUTS` rollouts of ``zn_duration``). The step and overhead
    default to the measured ones of composed workers (``compose``) or of one
    process per node.
    """
    if step_s is None:
        step_s = COMPOSED_STEP_S if compose else STEP_S
    if overhead_s is None:
        overhead_s = COMPOSED_OVERHEAD_S if compose else OVERHEAD_S

    def rollout_s(seconds):
        return (seconds / control_period + 1) * step_s + overhead_s

    total = graph_rollouts(population, generations) * rollout_s(duration) \
        + ZN_ROLLOUTS * rollout_s(zn_duration)
    return total / max(1, int(workers))


def choose_reading(data, estimate, budget=TUNING_BUDGET_S):
    """
    Return ``(reading, best, seconds of best, note)``: the reading of the graph run.

    Parameters
    ----------
    data : dict
        The study's JSON (:func:`~mjopd_ros.study.run.run_study`).
    estimate : callable
        ``estimate(control_period)``: estimated graph tuning seconds.
    budget : float
        Seconds allowed.

    """
    best = report.best_reading(data)
    if best is None:
        return None, None, math.nan, 'the study has no readings'
    seconds = estimate(best['control_period'])
    label = report.reading_label(best)
    if seconds <= budget:
        return best, best, seconds, (
            f'the graph GA runs at {label}, where the most claims hold ({best["holds"]} of '
            f'{len(CLAIMS)}); estimated graph tuning time {seconds:.0f} s, within the '
            f'{budget:.0f} s budget')
    at_default = [r for r in data['readings'] if math.isclose(r['control_period'],
                                                              DEFAULT_PERIOD)]
    fallback = max(at_default, key=lambda r: r['holds'], default=None)
    text = (f'the most claims hold at {label} ({best["holds"]} of {len(CLAIMS)}), but the '
            f'graph would need about {seconds:.0f} s to tune it, {seconds - budget:.0f} s '
            f'over the {budget:.0f} s budget')
    if fallback is None:
        return None, best, seconds, text + '; no 1 ms reading in the study'
    return fallback, best, seconds, (
        text + f'; the graph GA runs at {report.reading_label(fallback)} instead '
        f'({fallback["holds"]} of {len(CLAIMS)} in the study; estimated '
        f'{estimate(fallback["control_period"]):.0f} s)')


def tuner_parameters(reading, kp_factors, kd_factors):
    """Return the tuner parameters of a study reading (zn: the paper's ZN-PD gains)."""
    dt = reading['control_period']
    return {'task.control_period': dt,
            'task.substeps': reading.get('substeps') or substeps_for(dt),
            'normalization': reading['normalization'], 'bounds': reading['bounds'],
            'kp_factors': list(kp_factors), 'kd_factors': list(kd_factors),
            'zn_source': 'paper'}


def graph_ratios(tables):
    """
    Return ``{claim: MJ-OPD / ZN-PD}`` of the graph run (None without both columns).

    ``tables`` is the report's tables.json: its ``mj-opd`` column (our GA through
    the graph) against its ``zn-pd-paper`` column (the paper's ZN gains).
    """
    by_role = {c.get('role'): c for c in (tables or {}).get('columns', [])}
    ours, zn = by_role.get('mj-opd'), by_role.get('zn-pd-paper')
    if ours is None or zn is None:
        return None
    try:
        return ratios(ours['metrics'], zn['metrics'])
    except (KeyError, TypeError):
        return None


def _ratio(value):
    return '—' if value is None or not math.isfinite(value) else f'{value:.3g}'


def reproduction_section(data, mechanism_text, choice, graph=None, seconds=None,
                         files=()):
    """
    Return the "Reproduction" section of the demo's report.md (Markdown text).

    Parameters
    ----------
    data : dict or None
        The demo's study JSON (None: no study ran).
    mechanism_text : str
        The study's explanation of the claims that do not hold at the graph's
        reading (:func:`mjopd_ros.study.mechanism.markdown`).
    choice : str
        Which reading the graph run used, and why.
    graph : dict or None
        ``{claim: ratio}`` of the graph run (:func:`graph_ratios`).
    seconds : float or None
        Wall seconds of the study.
    files : sequence of str
        The study's files in the run directory.

    """
    lines = ['', '## Reproduction', '']
    if data is None:
        lines += [f'No study ran (`--no-study`). {choice[0].upper()}{choice[1:]}.', '']
        return '\n'.join(lines)
    seeds = data['readings'][0]['seeds'] if data['readings'] else []
    took = f' in {seconds:.0f} s' if seconds is not None else ''
    lines += [
        "Which readings of the paper's open choices (control period, search intervals, "
        'normalization of Eq. 14) reproduce which claims: the in-process study of '
        f'`mjopd study` on seeds {", ".join(map(str, seeds))}{took} (`mjopd study` runs '
        'seeds 0-4 over 1, 0.5, 0.2 and 0.1 ms). A cell is the median over the seeds of '
        "MJ-OPD / ZN-PD (ZN-PD: the paper's ZN gains at the same control period); "
        f'{report.HOLDS} the claim holds, {report.FAILS} it does not.', '',
        report.table(data), '',
        f'**The graph run:** {choice}.', '']
    if graph is not None:
        marks = {c: verdict(PAPER_RATIOS[c], graph[c]) for c in CLAIMS}
        lines += ["The graph run's own ratios (its MJ-OPD gains against the paper's ZN-PD "
                  'gains, both rolled out through the graph):', '',
                  '| | ' + ' | '.join(CLAIMS) + ' | holds |', '|' + '---|' * (len(CLAIMS) + 2),
                  '| paper | ' + ' | '.join(_ratio(PAPER_RATIOS[c]) for c in CLAIMS)
                  + f' | {len(CLAIMS)} |',
                  '| graph run | ' + ' | '.join(
                      f'{_ratio(graph[c])} {report.HOLDS if marks[c] else report.FAILS}'
                      for c in CLAIMS) + f' | {sum(marks.values())} |', '']
    if mechanism_text:
        lines += [mechanism_text.replace('## Why a claim fails', '### Why a claim fails')
                  .replace('\n### ', '\n#### ').replace(
                      f'![mechanism]({mechanism.FIGURE})',
                      f'![mechanism](study/{mechanism.FIGURE})'), '']
    if files:
        lines += ["The study's files: " + ', '.join(f'`study/{f}`' for f in files) + '.', '']
    return '\n'.join(lines)
