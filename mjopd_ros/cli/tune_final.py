"""
The deployable part of ``mjopd tune`` in-process (docs/design.md section 10).

The reference gains (our ZN gains, or the bandwidth rule's where ZN cannot serve), the
sweeps, the final check of all joints together and what the user is told: on the
first lines of the output, a joint that kept its reference gains, a final cost worse
than the reference's, a gain on an edge of its interval or at the margin limit, a
torque that chatters or saturates; a set that fails the check is not written (one
line naming the joints, exit 1).
"""

from mjopd_ros.cli.args import UsageError
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.final_check import CHATTER_AT_LIMIT

from mjopd_ros.core.reference import NoReferenceError, reference_gains
from mjopd_ros.core.rollout import simulate

SATURATION_WARNING = CHATTER_AT_LIMIT
"""A joint at its torque limit on this fraction of the samples or more is named."""


def lenient_zn(task, args):
    """Return ``{joint: ZNResult or None}``: None where ZN finds no sustained oscillation."""
    from mjopd_ros.cli.options import gains_from_args
    from mjopd_ros.cli.zn import DEFAULT_STEP

    hold = gains_from_args(args, 'hold_gains', task=task)
    step = getattr(args, 'step', DEFAULT_STEP)
    results = {}
    for j, name in enumerate(task.joints):
        try:
            results[name] = ziegler_nichols.run(task, j, simulate, step=step, hold_gains=hold)
        except (RuntimeError, ValueError):
            results[name] = None
    return results


def reference_of(task, args, constraint, zn_results=None):
    """Return the :class:`~mjopd_ros.core.reference.ReferenceGains` (UsageError if none)."""
    zn_results = lenient_zn(task, args) if zn_results is None else zn_results
    try:
        return reference_gains(task, constraint, zn_results)
    except NoReferenceError as exc:
        raise UsageError(f'argument --min-phase-margin: {exc}; expected limits the robot '
                         'can meet (e.g. --min-phase-margin 30) or a slower --control-period'
                         ) from None


def warning_lines(summary):
    """Return the lines that go first: failures and what a user must know."""
    check = summary['final']
    lines = []
    if check['status'] != 'passed':
        lines.append(f'mjopd tune: error: the final check of all joints together failed '
                     f'({"; ".join(check["reasons"])}): joints '
                     f'{", ".join(check["failed_joints"])}; no gains file written')
    for joint, why in summary.get('kept_reference', {}).items():
        lines.append(f'{joint}: kept its reference gains (the GA answer was {why})')
    for joint, better in summary['improved'].items():
        if not better:
            lines.append(f'{joint}: warning: final cost {check["cost"][joint]:.4g} is not '
                         f'below the reference gains\' {check["reference_cost"][joint]:.4g}')
    for hit in summary.get('at_bound', []):
        where = (f'its {"phase" if hit["margin"] == "pm" else "gain"} margin is at the '
                 "constraint's limit (the constraint, not Eq. 14, decided its gains)"
                 if hit['bound'] == 'margin'
                 else f'K{hit["gain"]} on the {hit["bound"]} edge of its search interval')
        lines.append(f'{hit["joint"]}: note: {where}')
    for joint in check['chatter']:
        lines.append(f'{joint}: warning: the torque chatters at its limits (at the limit on '
                     f'{100 * check["saturated"][joint]:.0f} % of the samples, changing sign '
                     'on 10 % or more of the steps)')
    for joint, fraction in check['saturated'].items():
        if fraction >= SATURATION_WARNING:
            lines.append(f'{joint}: warning: the torque is at its limit on '
                         f'{100 * fraction:.0f} % of the samples')
    plants = check['plants']
    for key, what in (('diverged', 'diverged'), ('chatter', 'chattered at the torque limits')):
        if plants[key]:
            lines.append(f'warning: on {plants[key]} of {plants["count"]} sampled plants '
                         f'(docs/design.md section 8) the whole task {what} with these gains')
    return lines


def detail_lines(summary):
    """Return the final check's per-joint lines (cost, margins, reference)."""
    check = summary['final']
    lines = [f'final check of all joints together: {check["status"]} (cost per joint: '
             "Eq. 14, unitless, against the reference gains' own)"]
    margins = check.get('margins') or {}
    reference = summary.get('reference', {})
    for joint, cost in check['cost'].items():
        m = margins.get(joint)
        text = '' if m is None else (
            f', PM {_fmt(m["pm_deg"], "deg")}, GM {_fmt(m["gm_db"], "dB")}, '
            f'crossover {_fmt(m["crossover_hz"], "Hz")}')
        ref = '' if joint not in reference else f', reference gains {_source(reference[joint])}'
        lines.append(f'  {joint}: cost {cost:.4g} (reference {check["reference_cost"][joint]:.4g})'
                     f'{text}{ref}')
    return lines


def _fmt(value, unit):
    return 'none' if value is None else f'{value:.3g} {unit}'


def _source(entry):
    scale = entry.get('bandwidth_scale', 1.0)
    return entry['source'] + (f' x w {scale:.3g}' if scale != 1.0 else '')
