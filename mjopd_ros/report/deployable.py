"""
The report's "Margins" and "Final check" sections (docs/design.md section 10).

From the bag's final status: the tuner node's final check of all joints together
(``final``), the constraint and margins of the tuning's summary, the reference gains
(ZN or the bandwidth rule) and the hardware profile; ``margins.png``, each joint's Bode
plot at its worst configuration (:mod:`mjopd_ros.report.bode`), drawn from the bag's
task and the tuned gains. A run without a final check (the paper arm's without a
constraint, an interrupted run) gets a line saying so.
"""

from mjopd_ros.bag.settings import task_from_settings
from mjopd_ros.core.joint_margins import joint_margins, task_loops

MARGINS_FIGURE = 'margins.png'
"""The Bode figure of the tuned gains."""


def _fmt(value, unit, digits=3):
    return 'none' if value is None else f'{value:.{digits}g} {unit}'


def reference_name(reference):
    """
    Return section 10's reference gains in words, from a final status' ``reference``.

    ``{joint: {'source': 'zn' | 'bandwidth', 'bandwidth_scale'?}}``: "our ZN gains", "the
    bandwidth rule's gains (w x 0.522)", or which joints have which.
    """
    by_source = {}
    for joint, entry in reference.items():
        by_source.setdefault(entry.get('source'), []).append(joint)
    scales = {e.get('bandwidth_scale', 1.0) for e in reference.values()
              if e.get('source') == 'bandwidth'}
    scale = '' if scales <= {1.0} else f' (w x {min(scales):.3g})'
    names = {'zn': 'our ZN gains', 'bandwidth': f"the bandwidth rule's gains{scale}"}
    if len(by_source) == 1:
        return names.get(next(iter(by_source)), 'the reference gains')
    return '; '.join(f'{names.get(source, source)} on {", ".join(joints)}'
                     for source, joints in by_source.items())


def summary_flag(final):
    """Return the summary's line on the final check: failed, chatter, saturation, or fine."""
    if not final:
        return []
    flags = [f'{joint} chatters at its torque limits' for joint in final['chatter']]
    flags += [f'{joint} at its torque limit on {100 * f:.0f} % of the samples'
              for joint, f in final['saturated'].items() if f >= 0.05]
    plants = final['plants']
    flags += [f'{plants[key]} of {plants["count"]} sampled plants {what}'
              for key, what in (('diverged', 'diverged'), ('chatter', 'chattered'))
              if plants[key]]
    if final['status'] != 'passed':
        flags.insert(0, 'the final check failed (' + '; '.join(final['reasons']) + ')')
    if flags:
        return ['**Warning:** ' + '; '.join(flags) + ' (see Final check).', '']
    return ['Final check of all joints together passed: no chatter, no saturation, no '
            f'sampled plant lost of {plants["count"]}.', '']


def margins_lines(status, figure=None):
    """Return the "Margins" section's lines (the constraint, a table per joint)."""
    summary = (status or {}).get('summary') or {}
    final = (status or {}).get('final') or {}
    margins = final.get('margins') or summary.get('margins')
    lines = ['## Margins', '']
    if not margins:
        return lines + ['No margin constraint in this run (the paper arm keeps its ideal '
                        "plant and the paper's GA; mjopd tune --min-phase-margin asks for "
                        'one).', '']
    constraint = summary.get('constraint') or {}
    lines += ["Each joint's linear loop over the task's 21 configurations and payloads "
              f'(docs/design.md section 10), asked: PM >= '
              f'{_fmt(constraint.get("min_pm_deg"), "deg")}, GM >= '
              f'{_fmt(constraint.get("min_gm_db"), "dB")}, stable.', '',
              '| joint | PM | GM | crossover | stable | worst sample | worst payload |',
              '|---|---|---|---|---|---|---|']
    for joint, m in margins.items():
        worst = m.get('worst') or {}
        lines.append(f'| {joint} | {_fmt(m["pm_deg"], "deg")} | {_fmt(m["gm_db"], "dB")} | '
                     f'{_fmt(m["crossover_hz"], "Hz")} | {"yes" if m["stable"] else "NO"} | '
                     f'{worst.get("sample")} | {worst.get("payload_kg")} kg |')
    if figure:
        lines += ['', f'![Bode plot of every joint at its worst configuration]({figure})']
    return lines + ['']


def final_lines(status):
    """Return the "Final check" section's lines."""
    final = (status or {}).get('final')
    lines = ['## Final check', '']
    if not final:
        return lines + ['No final check recorded (an interrupted run, or mode zn).', '']
    reference = (status or {}).get('reference') or {}
    together = final.get('together')
    lines += [f'All joints together with the tuned gains: **{final["status"]}**'
              + (f' ({"; ".join(final["reasons"])})' if final['reasons'] else '') + '.', '']
    if together is not None:
        lines += [f'- coupled linear loop: {"stable" if together["stable"] else "UNSTABLE"}, '
                  f'spectral radius {together["spectral_radius"]:.4f}']
    plants = final['plants']
    lines += [f'- nominal rollout: {"diverged" if final["diverged"] else "completed"}; '
              f'chatter: {", ".join(final["chatter"]) or "none"}',
              f'- {plants["count"]} sampled plants (docs/design.md section 8): '
              f'{plants["diverged"]} diverged, {plants["chatter"]} chattered', '',
              '| joint | cost | reference cost | at torque limit | reference gains |',
              '|---|---|---|---|---|']
    for joint, cost in final['cost'].items():
        ref = reference.get(joint, {})
        source = ref.get('source', 'the initial gains')
        if ref.get('bandwidth_scale', 1.0) != 1.0:
            source += f' (w x {ref["bandwidth_scale"]:.3g})'
        lines.append(f'| {joint} | {cost:.4g} | {final["reference_cost"][joint]:.4g} | '
                     f'{100 * final["saturated"][joint]:.1f} % | {source} |')
    kept = ((status or {}).get('summary') or {}).get('kept_reference') or {}
    if kept:
        lines += ['', 'Kept their reference gains (the GA answer was infeasible or no '
                  'better): ' + ', '.join(f'{j} ({why})' for j, why in kept.items()) + '.']
    return lines + ['', "Costs are Eq. 14 (unitless) against the reference gains' own "
                    'rollout on the same plant.', '']


def margins_figure(run, outdir):
    """Write :data:`MARGINS_FIGURE` for the run's tuned gains; return its name or None."""
    from mjopd_ros.report.bode import bode_curve, write_bode_png

    status = run.status or {}
    gains = ((status.get('summary') or {}).get('gains'))
    if not gains or not (status.get('final') or {}).get('margins'):
        return None
    try:
        task = task_from_settings(run.settings)
    except ValueError:
        return None
    loops = task_loops(task)
    curves = []
    for joint in task.joints:
        g = gains[joint]
        margins = joint_margins(loops[joint], g['p'], g['d'], g.get('i', 0.0))
        curves.append(bode_curve(loops[joint], margins, g['p'], g['d'], g.get('i', 0.0)))
    write_bode_png(outdir / MARGINS_FIGURE, curves, "tuned gains at each joint's worst "
                   'configuration')
    return MARGINS_FIGURE
