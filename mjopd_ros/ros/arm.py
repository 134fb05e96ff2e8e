"""
The simulated arm of the plant node: its state, integrator, divergence and sensing.

A mixin of :class:`mjopd_ros.nodes.plant.Plant` (no rclpy here): the paper arm keeps
plain floats and the compiled :func:`mjopd_ros.core.rollout.hold_interval`; a URDF chain
integrates numpy arrays in place with
:func:`mjopd_ros.core.chain_rollout.chain_hold_interval`; with sensing on, the stages
of :mod:`mjopd_ros.core.closed_loop` measure the state and actuate the command, as
the in-process rollout does.
"""

from mjopd_ros.core import closed_loop
from mjopd_ros.core import rollout
from mjopd_ros.core.chain_rollout import chain_diverged, chain_hold_interval
import numpy as np


class SimulatedArm:
    """State and stages of the plant's arm (reads the plant's ``config`` attributes)."""

    # -- the arm -----------------------------------------------------------------------

    def _positions(self):
        return (self._q1, self._q2) if self._paper else self._qa

    def _velocities(self):
        return (self._v1, self._v2) if self._paper else self._va

    def _integrate(self, tau):
        """Integrate one hold interval with the applied torques ``tau``."""
        if self._paper:
            self._q1, self._q2, self._v1, self._v2 = rollout.hold_interval(
                self._p, self._q1, self._q2, self._v1, self._v2, tau[0], tau[1],
                self._period, self._substeps)
        else:
            arrays, damping, friction, velocity = self._chain
            chain_hold_interval(arrays, damping, friction, velocity, self._qa, self._va,
                                np.asarray(tau, dtype=float), self._period, self._substeps,
                                self._buf, self._work)

    def _diverged(self):
        if self._paper:
            return rollout.is_diverged(self._q1, self._q2, self._v1, self._v2)
        return chain_diverged(self._qa, self._va)

    def _saturate(self, torques):
        limits = self._limits
        return [min(max(torques[j], -limits[j]), limits[j]) for j in range(self._n)]

    # -- sensing -----------------------------------------------------------------------

    def _begin_sensing(self):
        """Zero the sensing state and draw the rollout's position noise (core.closed_loop)."""
        config = self.config
        n = self._n
        self._sense_state, self._history = closed_loop.state(n, self._delay)
        sigma = config.sensing.position_noise
        shape = (self._samples, n)
        self._noise = np.zeros(shape) if sigma == 0 \
            else np.random.default_rng(config.seed).normal(0.0, sigma, size=shape)
        self._qm = np.empty(n)
        self._vm = np.empty(n)
        self._applied = np.empty(n)
        self._command_row = np.empty(n)
        self._measured_k = -1

    def _measured(self):
        """Return (qm, vm) of the current sample: what joint_states carries."""
        if not self._sensed or not self._running or not self.lockstep:
            return self._positions(), self._velocities()
        k = self._k
        if self._measured_k == k:  # A re-send (watchdog): measured once per sample.
            return self._qm, self._vm
        self._measured_k = k
        closed_loop.measure(k, np.asarray(self._positions(), dtype=float),
                            np.asarray(self._velocities(), dtype=float),
                            self._noise[k], self._encoder_step, self._alpha,
                            self._velocity_mode, self._period, self._sense_state, self._qm,
                            self._vm)
        return self._qm, self._vm

    def _actuate(self, torques):
        """Return the torque applied over the coming interval for the command ``torques``."""
        if not self._sensed:
            return self._saturate(torques)
        command = self._command_row
        command[:] = torques
        closed_loop.actuate(self._k, command, self._limits_array, self._rate_step,
                            self._delay, self._history, self._sense_state, self._applied)
        return self._applied.tolist()
