"""
The study's outputs: the Markdown report and the heatmap (matplotlib, Agg).

The table has one row per reading and one column per claim: the median ratio
MJ-OPD / ZN-PD over the seeds and a verdict mark (``✓`` holds, ``✗`` does
not), the paper's ratios in the first row. The heatmap shows the same, claims
x readings, colour = log10 of the median ratio (blue: MJ-OPD lower).
"""

import math

from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.study.paper import CLAIMS, PAPER_RATIOS

HOLDS, FAILS = '✓', '✗'
HEATMAP = 'study_heatmap.png'
DPI = 100


def reading_label(reading):
    """Return ``'1 ms, fixed, reference'`` for a reading of the JSON (``, typical`` if sensed)."""
    text = (f'{reading["control_period"] * 1e3:g} ms, {reading["bounds"]}, '
            f'{reading["normalization"]}')
    return f'{text}, {reading["sensing"]}' if 'sensing' in reading else text


def _ratio(value):
    return '—' if value is None or not math.isfinite(value) else f'{value:.3g}'


def table(data):
    """Return the Markdown table readings x claims (median ratio and verdict mark)."""
    head = '| reading | substeps | ' + ' | '.join(CLAIMS) + ' | holds |'
    lines = [head, '|' + '---|' * (len(CLAIMS) + 3)]
    lines.append('| paper (Tables II-V) | | '
                 + ' | '.join(_ratio(PAPER_RATIOS[c]) for c in CLAIMS) + ' | 8 |')
    for r in data['readings']:
        cells = [f'{_ratio(r["ratios"][c]["median"])} {HOLDS if r["verdicts"][c] else FAILS}'
                 for c in CLAIMS]
        lines.append(f'| {reading_label(r)} | {r["substeps"]} | ' + ' | '.join(cells)
                     + f' | {r["holds"]} |')
    return '\n'.join(lines)


def paper_gains_table(data, details):
    """Return the Markdown table of the paper's MJ-OPD gains at each control period."""
    status = {(p['control_period'], p.get('sensing', 'ideal')): p
              for p in details.get('paper_gains', [])}
    lines = ['| control period | substeps | rollout | chatter samples (joint1, joint2) | '
             + ' | '.join(CLAIMS) + ' |', '|' + '---|' * (len(CLAIMS) + 4)]
    for p in data['paper_gains']:
        d = status.get((p['control_period'], p.get('sensing', 'ideal')), {})
        period = f'{p["control_period"] * 1e3:g} ms' + (f', {p["sensing"]}' if 'sensing' in p
                                                        else '')
        lines.append(f'| {period} | {d.get("substeps", "")} | '
                     f'{d.get("status", "")} | '
                     f'{", ".join(map(str, d.get("chatter", [])))} | '
                     + ' | '.join(_ratio(p['ratios'][c]) for c in CLAIMS) + ' |')
    return '\n'.join(lines)


def gains_table(data):
    """Return the Markdown table of each reading's tuned gains (median over seeds)."""
    lines = ['| reading | ' + ' | '.join(f'{j} {g}' for j in JOINT_NAMES
                                         for g in ('Kp', 'Kd')) + ' | at bound |',
             '|' + '---|' * (2 * len(JOINT_NAMES) + 2)]
    for r in data['readings']:
        cells = []
        for j in JOINT_NAMES:
            for g in ('p', 'd'):
                values = sorted(s[j][g] for s in r['gains'])
                lo, mid, hi = values[0], values[len(values) // 2], values[-1]
                cells.append(f'{mid:.4g} [{lo:.4g}, {hi:.4g}]')
        hits = ', '.join(f'{h["joint"]} K{h["gain"]} {h["bound"]} (seed {h["seed"]})'
                         for h in r['at_bound']) or '—'
        lines.append(f'| {reading_label(r)} | ' + ' | '.join(cells) + f' | {hits} |')
    return '\n'.join(lines)


def best_reading(data):
    """Return the reading holding the most claims (the first of equals in grid order)."""
    return max(data['readings'], key=lambda r: r['holds'], default=None)


def write_heatmap(data, path):
    """Write the heatmap claims x readings (colour log10 median ratio, verdict marked)."""
    from matplotlib.figure import Figure
    import numpy as np

    readings = data['readings']
    values = np.full((len(CLAIMS), len(readings)), np.nan)
    for i, c in enumerate(CLAIMS):
        for k, r in enumerate(readings):
            median = r['ratios'][c]['median']
            if median is not None and median > 0:
                values[i, k] = math.log10(median)
    limit = max(0.5, float(np.nanmax(np.abs(values))) if np.isfinite(values).any() else 1.0)
    figure = Figure(figsize=(max(7.0, 3.0 + 0.8 * len(readings)), 5.5), layout='constrained')
    ax = figure.subplots()
    image = ax.imshow(np.ma.masked_invalid(values), cmap='RdBu_r', vmin=-limit, vmax=limit,
                      aspect='auto')
    for i, c in enumerate(CLAIMS):
        for k, r in enumerate(readings):
            median = r['ratios'][c]['median']
            mark = HOLDS if r['verdicts'][c] else FAILS
            dark = np.isfinite(values[i, k]) and abs(values[i, k]) > 0.6 * limit
            ax.text(k, i, f'{_ratio(median)}\n{mark}', ha='center', va='center', fontsize=7,
                    color='white' if dark else 'black')
    ax.set_yticks(range(len(CLAIMS)),
                  [f'{c} (paper {PAPER_RATIOS[c]:.2f})' for c in CLAIMS], fontsize=8)
    ax.set_xticks(range(len(readings)), [reading_label(r).replace(', ', '\n')
                                         for r in readings], fontsize=7)
    ax.set_title('MJ-OPD / ZN-PD, median over seeds\n(✓ claim holds, ✗ does not)', fontsize=10)
    figure.colorbar(image, ax=ax, label='log10 ratio')
    figure.savefig(path, dpi=DPI)


def markdown(data, details, mechanism_text=''):
    """Return the study's Markdown report."""
    best = best_reading(data)
    seeds = data['readings'][0]['seeds'] if data['readings'] else []
    lines = [
        '# Reproduction study: which readings of the paper reproduce which claims', '',
        f"Each reading is tuned with the paper's GA (2 joints x population 20 x 15 "
        f'generations) for seeds {", ".join(map(str, seeds))}. A cell is the median over '
        "the seeds of MJ-OPD / ZN-PD (ZN-PD: the paper's ZN gains at the same control "
        f'period); {HOLDS}: the claim holds (paper ratio < 0.95: ours < 0.95; paper ratio '
        f'in [0.95, 1.05]: ours in [0.95, 1.05]), {FAILS}: it does not.', '',
        table(data), '',
    ]
    if best is not None:
        lines += [f'Most claims hold at **{reading_label(best)}** ({best["holds"]} of '
                  f'{len(CLAIMS)}).', '']
    lines += ["## The paper's own MJ-OPD gains at each control period", '',
              "Ratios of the paper's MJ-OPD gains (Table I) against its ZN-PD gains. Chatter "
              'samples: torque at the limit and of the opposite sign to the previous sample '
              '(the sampled loop past its stability limit).', '',
              paper_gains_table(data, details), '',
              '## Tuned gains (median [min, max] over seeds) and bound hits', '',
              "A gain is at a bound when it is within 1 % of its interval's width from "
              'the edge.', '', gains_table(data), '']
    if mechanism_text:
        lines += [mechanism_text, '']
    lines += [f'![heatmap]({HEATMAP})', '']
    return '\n'.join(lines)
