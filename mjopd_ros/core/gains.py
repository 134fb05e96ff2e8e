"""
Gain presets and parsing (joint1 = base, joint2 = elbow).

Presets: the paper's Table I (:data:`mjopd_ros.core.paper.PRESETS`), ``zn-pd-paper``
(Ziegler-Nichols) and ``mj-opd-paper`` (the paper's GA result).
"""

import math
import numbers

from mjopd_ros.core.paper import PRESETS


def preset(name):
    """
    Return ``(kp, kd)`` tuples of the named preset.

    Raises
    ------
    ValueError
        If the name is not a preset; the message lists the valid names.

    """
    if name not in PRESETS:
        raise ValueError(f'unknown gains preset {name!r}; choose one of {sorted(PRESETS)}')
    entry = PRESETS[name]
    return tuple(entry['kp']), tuple(entry['kd'])


def check_gain(value, name):
    """
    Return ``value`` as a float if it is a finite, non-negative number.

    Integers are accepted (``ros2 param set`` sends 5000 as an INTEGER);
    booleans, strings, NaN, infinities and negatives are rejected.

    Raises
    ------
    ValueError
        Naming ``name`` and the bad value.

    """
    if isinstance(value, bool) or not isinstance(value, (int, float, numbers.Real)):
        raise ValueError(f'{name} must be a number, got {type(value).__name__} {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value}')
    if value < 0:
        raise ValueError(f'{name} must be >= 0, got {value}')
    return value
