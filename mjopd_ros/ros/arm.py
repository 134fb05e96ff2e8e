"""
The simulated arm of the plant node: its state, commands, integrator, divergence, sensing.

A mixin of :class:`mjopd_ros.nodes.plant.Plant` (no rclpy here): the arm (a URDF chain,
the paper's included) keeps one state, numpy arrays integrated in place with
:func:`mjopd_ros.core.chain_rollout.chain_hold_interval`; with sensing on, the stages
of :mod:`mjopd_ros.core.closed_loop` measure the state and actuate the command, as
the in-process rollout does.

Lock-step, the sensing state is zeroed at each rollout's start and the noise drawn as
:func:`mjopd_ros.core.closed_loop.noise_of` draws it. Free-running, the stages run as one
continuous *stream* (:meth:`SimulatedArm._start_stream`): sample k counts the periods
since the stream started (the plant's start, a reset, a return to the initial state
after a divergence, or a plan that arrives with changed sensing, seed or period), the state
and the command history start at zero there, and the noise of sample k is draw k (from
0) of ``normal(0.0, sigma, size=n)`` from a ``numpy.random.default_rng(seed)`` made at
the start: row k of the lock-step rollout's ``(N + 1, n)`` noise, bit for bit (numpy
fills the array row by row; ``test/test_free_running_sensing.py`` holds it).

The control step (saturate or take the actuated command, record the sample,
integrate, check divergence) is one compiled call, :func:`chain_step`, on arrays
allocated once per rollout: calling the chain's kernels one by one from Python cost
more in dispatch and small-array handling than the integration itself (issue 18).
"""

from mjopd_ros.core import closed_loop
from mjopd_ros.core.chain import ChainArrays, make_work
from mjopd_ros.core.chain_rollout import chain_diverged, chain_hold_interval, scratch
from numba import njit
import numpy as np


@njit(cache=True)
def chain_step(rotation, translation, axis, mass, com, inertia, gravity, plane, plane_gravity,
               damping, friction, friction_velocity, limits, command, saturate, q, v, tau,
               record_q, record_qd, record_tau, k, integrate, period, substeps, buf, work):
    """
    Apply one command to a URDF chain in place; return True if the new state diverged.

    ``tau`` becomes ``command`` saturated at ``limits`` (as the plant's
    ``min(max(t, -l), l)``) or, with ``saturate`` False, ``command`` as given (the
    actuated torque of the sensing stages); row ``k`` of the records gets the state and
    ``tau``; with ``integrate`` the state (``q``, ``v``) moves over one hold interval
    (:func:`~mjopd_ros.core.chain_rollout.chain_hold_interval`) and is checked with
    :func:`~mjopd_ros.core.chain_rollout.chain_diverged`. The chain's arrays are
    passed one by one (a tuple of arrays costs several microseconds to pass per call).
    """
    n = q.shape[0]
    for j in range(n):
        t = command[j]
        if saturate:
            low = -limits[j]
            if t < low:
                t = low
            if t > limits[j]:
                t = limits[j]
        tau[j] = t
        record_q[k, j] = q[j]
        record_qd[k, j] = v[j]
        record_tau[k, j] = t
    if not integrate:
        return False
    arrays = ChainArrays(rotation, translation, axis, mass, com, inertia, gravity, plane,
                         plane_gravity)
    chain_hold_interval(arrays, damping, friction, friction_velocity, q, v, tau, period,
                        substeps, buf, work)
    return chain_diverged(q, v)


class SimulatedArm:
    """State and stages of the plant's arm (reads the plant's ``config`` attributes)."""

    _step_chain = None  # the self._chain (and limits) self._step_arguments were built from
    _step_limits = None
    _step_arguments = ()

    # -- configuration -----------------------------------------------------------------

    def _init_arm(self, n):
        """Allocate the state of a URDF chain of ``n`` joints (integrated in place)."""
        self._n = n
        self._qa = np.zeros(n)
        self._va = np.zeros(n)
        self._buf = scratch(n)
        self._work = make_work(n)

    def _use_config(self, config):
        """Take a validated :class:`~mjopd_ros.config.plant.PlantConfig` into attributes."""
        self.config = config
        self._period = config.control_period
        self._substeps = config.substeps
        self._dt_ns = config.dt_ns
        self._limits = [float(v) for v in config.robot.torque_limits]
        self._limits_array = np.asarray(self._limits, dtype=float)
        r = config.robot
        self._chain = (r.arrays, np.asarray(r.viscous, dtype=float),
                       np.asarray(r.coulomb, dtype=float), float(r.coulomb_velocity))
        sensing = config.sensing
        self._sensed = not sensing.ideal
        self._encoder_step = sensing.encoder_step()
        self._alpha = sensing.filter_coefficient(config.control_period)
        self._velocity_mode = closed_loop.DIFFERENCE_VELOCITY \
            if sensing.velocity_estimate == 'difference' else closed_loop.EXACT_VELOCITY
        self._rate_step = sensing.torque_rate_limit * config.control_period
        self._delay = sensing.command_delay
        self._compensated = sensing.gravity_compensation

    def _set_initial_state(self):
        """Put the arm at its initial positions, at rest."""
        initial = self.config.initial_positions
        self._qa[:] = initial
        self._va[:] = 0.0

    # -- the arm -----------------------------------------------------------------------

    def _positions(self):
        return self._qa

    def _velocities(self):
        return self._va

    def _integrate(self, tau):
        """Integrate one hold interval with the applied torques ``tau``."""
        arrays, damping, friction, velocity = self._chain
        chain_hold_interval(arrays, damping, friction, velocity, self._qa, self._va,
                            np.asarray(tau, dtype=float), self._period, self._substeps,
                            self._buf, self._work)

    def _chain_command(self, torques, integrate):
        """
        Take the command ``torques`` at the current sample in one compiled call.

        Saturates (ideal) or actuates (sensing on) the command, records the sample and,
        with ``integrate``, integrates the hold interval; returns True if the new state
        diverged. The applied torque is left in ``self._tau`` (an array).
        """
        chain = self._chain
        if self._step_chain is not chain or self._step_limits is not self._limits_array:
            arrays, damping, friction, velocity = chain
            self._step_arguments = (*arrays, damping, friction, velocity, self._limits_array)
            self._step_chain = chain
            self._step_limits = self._limits_array
            self._tau = np.zeros(self._n)  # the applied torque of the latest step
            self._tau_command = np.zeros(self._n)
        if self._sensed:
            command = self._command_row
            command[:] = torques
            closed_loop.actuate(self._k, command, self._limits_array, self._rate_step,
                                self._delay, self._history, self._sense_state, self._applied,
                                self._hold, self._compensation_now())
            command = self._applied
        else:
            command = self._tau_command
            command[:] = torques
        k = self._recorded
        diverged = chain_step(*self._step_arguments, command, not self._sensed, self._qa,
                              self._va, self._tau, self._record_q, self._record_qd,
                              self._record_tau, k, integrate, self._period, self._substeps,
                              self._buf, self._work)
        self._recorded = k + 1
        return diverged

    def _command_torques(self, msg):
        """Return the command's torques mapped by joint name (chain order), or a reason."""
        names = list(msg.name)
        effort = list(msg.effort)
        n = self._n
        joints = list(self.config.joints)
        if len(names) != n or len(effort) != n:
            return f'need {n} names and {n} efforts, got {len(names)} and {len(effort)}'
        if sorted(names) != sorted(joints) or len(set(names)) != n:
            return f'joint names {names} differ from {joints}'
        by_name = dict(zip(names, effort))
        torques = [by_name[j] for j in joints]
        if not all(e - e == 0.0 for e in torques):  # False for NaN and infinities.
            return f'non-finite effort {torques}'
        return torques

    def _diverged(self):
        return chain_diverged(self._qa, self._va)

    def _saturate(self, torques):
        limits = self._limits
        return [min(max(torques[j], -limits[j]), limits[j]) for j in range(self._n)]

    # -- sensing -----------------------------------------------------------------------

    def _compensation_now(self):
        """Return the robot's own gravity compensation g(q_k) of the true state (or zeros)."""
        if self._compensated:
            closed_loop.gravity(self._chain[0], self._qa, self._compensation,
                                self._gravity_work)
        return self._compensation

    def _zero_sensing(self):
        """
        Start the sensing state at the current state, held (docs/design.md section 10).

        The command history is zero, the applied torque ``u_{-1}`` and the commands before
        the first one arrives are the torque that holds the arm where it is
        (:func:`~mjopd_ros.core.closed_loop.hold_torque`); the stage buffers are allocated.
        """
        n = self._n
        self._hold = closed_loop.hold_torque(self._chain[0], self._qa.copy(), self._compensated)
        self._sense_state, self._history = closed_loop.state(n, self._delay, self._hold)
        self._compensation = np.zeros(n)
        self._gravity_work = make_work(n)
        self._qm = np.empty(n)
        self._vm = np.empty(n)
        self._applied = np.empty(n)
        self._command_row = np.empty(n)

    def _begin_sensing(self):
        """Lock-step: zero the sensing state and draw the rollout's noise (core.closed_loop)."""
        config = self.config
        self._zero_sensing()
        sigma = config.sensing.position_noise
        shape = (self._samples, self._n)
        self._noise = np.zeros(shape) if sigma == 0 \
            else np.random.default_rng(config.seed).normal(0.0, sigma, size=shape)
        self._measured_k = -1

    def _measured(self):
        """Return (qm, vm) of the current sample: what joint_states carries."""
        if not self._sensed:
            return self._positions(), self._velocities()
        if not self.lockstep:  # Measured once per sample by the stream.
            return self._qm, self._vm
        if not self._running:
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

    def _actuate(self, torques, k=None):
        """
        Return the torque applied over the coming interval for the command ``torques``.

        ``k`` is the sample (None: the lock-step rollout's; free-running: the stream's).
        """
        if not self._sensed:
            return self._saturate(torques)
        command = self._command_row
        command[:] = torques
        closed_loop.actuate(self._k if k is None else k, command, self._limits_array,
                            self._rate_step, self._delay, self._history, self._sense_state,
                            self._applied, self._hold, self._compensation_now())
        return self._applied.tolist()

    # -- free-running: one continuous stream -------------------------------------------

    def _stream_settings(self):
        """Return what a free-running stream is defined by (a change restarts it)."""
        config = self.config
        return config.sensing, config.seed, config.control_period

    def _start_stream(self):
        """
        Free-running: start the sensing stream at the current state, its sample 0.

        Zeroes the sensing state and the command history, seeds the noise generator with
        ``sensing.seed`` and measures sample 0 (``_measured`` returns it).
        """
        self._stream_k = 0
        self._stream_of = self._stream_settings()
        if not self._sensed:
            return
        self._zero_sensing()
        sigma = self.config.sensing.position_noise
        self._noise_sigma = sigma
        self._noise_rng = np.random.default_rng(self.config.seed) if sigma > 0 else None
        self._noise_row = np.zeros(self._n)
        self._sense_stream()

    def _restart_stream_if_changed(self):
        """Free-running: restart the stream if its settings changed (a new config)."""
        if self._stream_settings() != self._stream_of:
            self._start_stream()

    def _sense_stream(self):
        """Measure the stream's current sample (its noise: the generator's next row)."""
        if self._noise_rng is not None:
            self._noise_row = self._noise_rng.normal(0.0, self._noise_sigma, size=self._n)
        closed_loop.measure(self._stream_k, np.asarray(self._positions(), dtype=float),
                            np.asarray(self._velocities(), dtype=float), self._noise_row,
                            self._encoder_step, self._alpha, self._velocity_mode,
                            self._period, self._sense_state, self._qm, self._vm)

    def _stream_actuate(self, torques):
        """Free-running: return the torque applied over the current sample's interval."""
        return self._actuate(torques, self._stream_k)

    def _stream_advance(self):
        """Free-running, after the interval was integrated: measure the next sample."""
        self._stream_k += 1
        if self._sensed:
            self._sense_stream()
