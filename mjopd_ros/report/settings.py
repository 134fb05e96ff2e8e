"""
The Settings section of ``report.md``: a bag's ``/mjopd/settings``, compactly.

One wrapped ``key=value`` paragraph per section, nested keys dotted; the tuner
parameters that repeat the GA settings or the task are left out.
"""

import json
import textwrap


def _flat(prefix, value, out):
    if isinstance(value, dict) and value:
        for k, v in value.items():
            _flat(f'{prefix}.{k}' if prefix else str(k), v, out)
    else:
        out[prefix] = value
    return out


def settings_lines(settings):
    """
    Return the settings compactly: one wrapped ``key=value`` paragraph per section.

    Tuner parameters that repeat the GA settings (``tuning``) or the task are left out.
    """
    flat = {k: _flat('', v, {}) if isinstance(v, dict) else v for k, v in settings.items()}
    tuning, task = flat.get('tuning') or {}, flat.get('task') or {}
    task_names = {'start_positions': 'start', 'goal_positions': 'goal'}
    if isinstance(flat.get('tuner'), dict) and isinstance(tuning, dict):
        flat['tuner'] = {
            k: v for k, v in flat['tuner'].items()
            if not (tuning.get(k, object()) == v or (k.startswith('task.') and task.get(
                task_names.get(k[5:], k[5:]), object()) == v))}
    lines = ['## Settings', '', 'From `/mjopd/settings` (tuner parameters that repeat the GA '
             'settings or the task are left out).', '', '```']
    sections = {k: v for k, v in flat.items() if isinstance(v, dict)}
    sections['run'] = {k: v for k, v in flat.items() if not isinstance(v, dict)}
    for section, values in sections.items():
        text = ' '.join(f'{k}={json.dumps(v, separators=(",", ":"))}'
                        for k, v in values.items())
        lines += textwrap.wrap(f'{section}: {text}', 99, subsequent_indent='  ',
                               break_on_hyphens=False, break_long_words=False)
    return lines + ['```', '']
