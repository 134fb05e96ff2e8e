"""
Progress of a tuning run: generations done, rollouts left, rate, ETA, timings (no rclpy).

The node logs and publishes what these return; they only compute.
"""

from mjopd_ros.interface.names import NS_PER_S
from mjopd_ros.tuner.resume import done_generations

COMPARISONS = 4
"""Rollouts of the comparison phase at most (zn-pd, mj-opd, zn-pd-paper, mj-opd-paper)."""


class PhaseTimer:
    """
    Wall time per phase of the run: ``timings`` ``{phase: seconds}`` of the phases left.

    Parameters
    ----------
    phase : str
        The phase the run starts in.
    now : float
        Its start (monotonic seconds).

    """

    def __init__(self, phase, now):
        self.phase = phase
        self.timings = {}
        self._start = now

    def enter(self, phase, now):
        """Start ``phase`` at ``now``; add the wall time of the previous one to ``timings``."""
        self.timings[self.phase] = self.timings.get(self.phase, 0.0) + now - self._start
        self.phase = phase
        self._start = now


def tuning_generations_done(tuning, settings):
    """Return ``{joint: generations done}`` of a live SequentialTuning."""
    state = {'joint_index': tuning.joint_index, 'reference_terms': tuning.reference_terms,
             'solver': None if tuning.solver is None or tuning.done
             else {'generation': tuning.solver.generation}}
    return done_generations(state, settings)[1]


def where(phase, tuning, settings):
    """Return how far the run got, for messages (``tuning`` None before the setup)."""
    if tuning is None:
        return f'phase {phase}'
    done = ', '.join(f'{joint} {n}/{settings.generations}'
                     for joint, n in tuning_generations_done(tuning, settings).items())
    return f'phase {phase}; generations done: {done}; {tuning.evaluations} evaluations'


def remaining_rollouts(settings, joint_index, generation, *, record_best, compare):
    """
    Return the rollouts left in the run.

    With sampled plants (``robust_samples`` S > 0) each GA candidate is S rollouts; a
    recorded best and a comparison are one.

    Parameters
    ----------
    settings : TuningSettings
        The GA settings.
    joint_index : int
        Index in ``settings.joint_order`` of the joint being tuned.
    generation : int
        Generations done of that joint (0 before its first).
    record_best : bool
        True when each generation's best is run again to record it.
    compare : bool
        True when the comparison rollouts follow.

    """
    per_generation = settings.population - (1 if settings.elitism else 0)
    remaining = 0
    for i in range(len(settings.joint_order)):
        if i < joint_index:
            continue
        done = generation if i == joint_index else 0
        left = settings.generations - done
        candidates = left * per_generation + (settings.population - per_generation
                                              if done == 0 else 0)
        remaining += candidates * max(1, settings.robust_samples)
        if record_best:
            remaining += left
    if compare:
        remaining += COMPARISONS
    return remaining


def rate_eta(elapsed, rollouts, remaining):
    """Return (rollouts per second over ``elapsed`` s, seconds for ``remaining``; NaN at 0/s)."""
    rate = rollouts / elapsed if elapsed > 0 else 0.0
    eta = remaining / rate if rate > 0 else float('nan')
    return rate, eta


def add_timing(stats, seconds, samples, loop_ns):
    """Add one rollout's wall time, samples and plant step-loop time to ``stats['timing']``."""
    timing = stats.setdefault('timing', {'rollout_s': 0.0, 'loop_s': 0.0, 'samples': 0})
    timing['rollout_s'] += seconds
    timing['samples'] += int(samples)
    try:
        timing['loop_s'] += int(loop_ns) / NS_PER_S
    except (TypeError, ValueError):
        pass
