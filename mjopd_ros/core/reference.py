"""
The reference gains of a margin-constrained tuning (docs/design.md section 10).

Each joint's reference is our ZN experiment's gains when the experiment found a
sustained oscillation and those gains meet the margin constraint on every loop of the
joint; else the bandwidth rule's gains (:func:`~mjopd_ros.core.joint_margins.bandwidth_gains`).
If the reference rollout of the whole task with those gains diverges, or the joints
are not stable together (:meth:`~mjopd_ros.core.constraint.MarginConstraint.check_set`),
every joint gets its bandwidth gains instead, their w scaled down (``Kp s^2``, ``Kd s``,
s from :data:`SCALES`) to the largest s at which all joints together are stable, every
joint still meets its margins and the whole task completes. The result says which reference each
joint got and why. A joint for which neither serves, or a reference rollout that still
diverges, is a :class:`NoReferenceError` naming the joints.
"""

from dataclasses import dataclass

from mjopd_ros.core.rollout import simulate

ZN = 'zn'
BANDWIDTH = 'bandwidth'
"""The two references a joint may get."""
SCALES = tuple(0.85 ** i for i in range(1, 31))
"""The bandwidth scales tried when the bandwidth gains are not stable together."""


class NoReferenceError(ValueError):
    """No reference gains serve; the message names the joints and why."""


@dataclass(frozen=True)
class ReferenceGains:
    """
    The reference (initial) gains of every joint, in chain order.

    Attributes
    ----------
    kp, kd : tuple of float
        The gains (N m/rad, N m s/rad).
    source : dict
        ``{joint: 'zn' | 'bandwidth'}``.
    reasons : dict
        ``{joint: why it has the bandwidth rule's gains}`` (joints with ZN gains absent).
    scale : float
        The bandwidth scale s (1: the rule's own gains).

    """

    kp: tuple
    kd: tuple
    source: dict
    reasons: dict
    scale: float = 1.0

    def as_dict(self):
        """Return ``{joint: {'source', 'reason'?}}`` (JSON-ready)."""
        return {joint: {'source': source, 'kp': kp, 'kd': kd,
                        **({'reason': self.reasons[joint]} if joint in self.reasons else {}),
                        **({'bandwidth_scale': self.scale} if source == BANDWIDTH else {})}
                for (joint, source), kp, kd in zip(self.source.items(), self.kp, self.kd)}


def _bandwidth(constraint, joint):
    bw = constraint.bandwidth(joint)
    if bw.kp is None:
        raise NoReferenceError(f'no gains of the bandwidth rule give {joint} the margins '
                               f'{constraint.describe()} ({bw.reason})')
    return float(bw.kp), float(bw.kd)


def _zn_or_reason(constraint, joint, result):
    """Return ``((kp, kd), None)`` of usable ZN gains, else ``(None, reason)``."""
    if result is None:
        return None, 'the ZN experiment found no sustained oscillation'
    kp, kd = (result['kp'], result['kd']) if isinstance(result, dict) else (result.kp, result.kd)
    feasible, _, margins = constraint.check(joint, float(kp), float(kd))
    if not feasible:
        pm = 'none' if margins.pm_deg is None else f'{margins.pm_deg:.1f} deg'
        gm = 'none' if margins.gm_db is None else f'{margins.gm_db:.1f} dB'
        return None, (f'the ZN gains miss the margins {constraint.describe()} (PM {pm}, '
                      f'GM {gm}, {"stable" if margins.stable else "unstable"})')
    return (float(kp), float(kd)), None


def reference_gains(task, constraint, zn_results):
    """
    Return the :class:`ReferenceGains` of ``task`` under ``constraint``.

    Parameters
    ----------
    task : Task
        The task (its robot, plant and sensing).
    constraint : MarginConstraint
        The margin constraint.
    zn_results : mapping
        ``{joint: ZNResult, its JSON dict (``kp``, ``kd``) or None}`` (None or absent: no
        sustained oscillation found).

    Raises
    ------
    NoReferenceError
        A joint without gains that meet the constraint, or a reference rollout that
        diverges with the bandwidth rule's gains.

    """
    gains, source, reasons = {}, {}, {}
    for joint in task.joints:
        zn, reason = _zn_or_reason(constraint, joint, zn_results.get(joint))
        if zn is None:
            gains[joint], source[joint], reasons[joint] = _bandwidth(constraint, joint), \
                BANDWIDTH, reason
        else:
            gains[joint], source[joint] = zn, ZN
    kp, kd = [gains[j][0] for j in task.joints], [gains[j][1] for j in task.joints]
    if constraint.check_set(kp, kd)[0] and not simulate(task, kp, kd).diverged:
        return ReferenceGains(tuple(kp), tuple(kd), source, reasons)
    why = 'the reference gains are not stable with all joints together, or their rollout diverged'
    for joint in task.joints:
        if source[joint] == ZN:
            source[joint], reasons[joint] = BANDWIDTH, why
    bandwidth = [_bandwidth(constraint, j) for j in task.joints]
    for scale in (1.0,) + SCALES:
        kp = [g[0] * scale ** 2 for g in bandwidth]
        kd = [g[1] * scale for g in bandwidth]
        if constraint.check_set(kp, kd)[0] and all(
                constraint.check(j, kp[i], kd[i])[0] for i, j in enumerate(task.joints)):
            record = simulate(task, kp, kd)
            if not record.diverged:
                return ReferenceGains(tuple(kp), tuple(kd), source, reasons, scale)
    raise NoReferenceError(f"no scale of the bandwidth rule's gains down to {SCALES[-1]:.3g} "
                           f'keeps {", ".join(task.joints)} stable together with the margins '
                           f'{constraint.describe()} and completes the task')
