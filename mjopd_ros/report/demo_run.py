"""
The section ``mjopd demo`` appends to report.md: its run, phases and rollout time.

The phase table adds up: the top-level rows (the study, the worker graphs' phase, the
evaluation and the rest) sum to the total; the rows 'of it' (the tuner's setup, ZN, GA
and comparison rollouts, and the rest of the graph phase: bring-up and shutdown) sum
to the graph phase's row.
"""

from mjopd_ros.report.tables import PAPER_ROBOT

GRAPH_PHASE = 'bring-up, tuner and shutdown'
"""The key of ``demo.json``'s ``timings`` that holds the worker graphs' whole phase."""
TUNER_PHASES = (('tuner setup', 'the tuner setup'), ('tuner zn', 'Ziegler-Nichols'),
                ('tuner ga', 'the GA'), ('tuner compare', 'the comparison rollouts'))
"""The tuner's phases inside the graph phase: (``timings`` key, row name)."""
TOP = (('reproduction study (in-process)', 'the reproduction study (in-process)'),
       (GRAPH_PHASE, 'the worker graphs: bring-up, tuner and shutdown'),
       ('evaluation (report, figures)', 'the evaluation (report, figures)'))
"""The top-level phases: (``timings`` key, row name)."""


def phase_rows(timings):
    """
    Return ``[(row name, seconds, part of the graph phase)]`` of ``demo.json``'s timings.

    Each group ends with its rest (the wall time no named phase holds, when 0.05 s or
    more), so the parts sum to their phase and the top-level rows to the total.
    """
    rows = []
    for key, name in TOP:
        if key not in timings:
            continue
        rows.append((name, timings[key], False))
        if key == GRAPH_PHASE:
            parts = [(label, timings[k]) for k, label in TUNER_PHASES if k in timings]
            rows += [(label, seconds, True) for label, seconds in parts]
            rest = timings[key] - sum(seconds for _, seconds in parts)
            if rest >= 0.05:
                rows.append(('the rest: bring-up and shutdown of the graphs', rest, True))
    if 'total' in timings:
        rest = timings['total'] - sum(seconds for _, seconds, part in rows if not part)
        if rest >= 0.05:
            rows.append(('the rest: start, run directory, demo.json', rest, False))
    return rows


def phase_lines(timings):
    """Return the Markdown phase table (rows 'of it' under the graph phase) and its total."""
    lines = ['| phase | wall time (s) |', '|---|---|']
    lines += [f'| {"... of it: " if part else ""}{name} | {seconds:.1f} |'
              for name, seconds, part in phase_rows(timings)]
    if 'total' in timings:
        lines.append(f'| **total** | **{timings["total"]:.1f}** |')
    return lines + ['', "The rows '... of it' add up to the worker graphs' row; the other "
                    'rows add up to the total.']


def where_time_goes(info):
    """Return lines on the rollouts' time: step loop, per-rollout overhead, worker use."""
    timing = info.get('timing') or {}
    rollouts = info.get('rollouts') or 0
    samples = timing.get('samples') or 0
    if not rollouts or not samples:
        return []
    busy = timing['rollout_s']
    loop = timing['loop_s']
    phases = sum(info['timings'].get(f'tuner {name}', 0.0) for name in ('zn', 'ga', 'compare'))
    lines = [f'{rollouts} rollouts, {samples} control steps: {busy:.1f} worker-seconds in '
             f'rollouts, {busy / rollouts:.3f} s per rollout',
             f'plant step loop {loop:.1f} s: {1e3 * loop / samples:.3f} ms per control step '
             f'(plant -> controller -> plant)',
             f'outside the step loop (gains, reset, start and plan, executed_trajectory): '
             f'{(busy - loop) / rollouts * 1e3:.0f} ms per rollout']
    if phases > 0:
        lines.append(f'workers busy {100 * busy / (phases * info["workers"]):.0f} % of the '
                     f'ZN, GA and comparison phases ({info["workers"]} workers, '
                     f'{phases:.1f} s)')
    return lines


def demo_section(info):
    """Return the Markdown section the demo appends to report.md."""
    timings = info['timings']
    robot = info.get('robot', PAPER_ROBOT)
    on_robot = '' if robot == PAPER_ROBOT else f'{robot}, '
    lines = ['', '## The demo run', '',
             f'`mjopd demo`: {on_robot}{info["workers"]} worker graphs, seed {info["seed"]}, '
             f'population '
             f'{info["population"]}, {info["generations"]} generations, record '
             f'{info["record"]}; {info["rollouts"]} rollouts through the graph '
             f'({info["retries"]} retried, {info["failed"]} failed).'
             + (' A retried rollout timed out or was aborted and ran again on another '
                'worker; `nodes.log` may then show "aborted: reset during the rollout" '
                'from a plant that was reset while the first attempt still ran.'
                if info['retries'] else ''), '']
    lines += phase_lines(timings)
    breakdown = where_time_goes(info)
    if breakdown:
        lines += ['', 'Where the time of the rollouts goes:', ''] + [f'- {b}' for b in breakdown]
    if info.get('zn'):
        lines += ['', 'Our Ziegler-Nichols experiment through the graph:', '',
                  '| joint | Ku (N m/rad) | Tu (s) | Kp (N m/rad) | Kd (N m s/rad) |',
                  '|---|---|---|---|---|']
        lines += [f'| {j} | {r["ku"]:.6g} | {r["tu"]:.6g} | {r["kp"]:.6g} | {r["kd"]:.6g} |'
                  for j, r in info['zn'].items()]
    lines.append('')
    return '\n'.join(lines)
