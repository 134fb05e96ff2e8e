"""
The control laws: the controller types as a table of strategies (docs/design.md sections 3, 9).

Each controller type is one :class:`ControllerType` in :data:`CONTROLLERS`: its name, the
gains it reads (names of :data:`GAIN_ROWS`, the rows of a gains matrix and the kinds of the
pd_controller's ``gains.<joint>.<kind>`` parameters), the size of its per-joint state and
three functions of one source of truth:

- ``law``, the definition: one joint's command
  ``law(gains, state, q_des, q, qd_des, qd, dt) -> (command, state)``, ``gains`` and
  ``state`` tuples of floats (the type's gains in its order, its state); plain Python;
- ``compiled``, its twin for the compiled kernels: ``numba.njit`` of the very same
  function (no fast-math, so it computes the same bits; test/test_control_law.py checks it
  on random inputs), reached through :func:`command_compiled` by the type's ``code``;
- ``step``, every joint at once for the pd_controller node (plain Python lists, its per-step
  path): ``step(gains, state, q_des, q, qd_des, qd, dt) -> list of commands``, ``gains``
  the type's gain rows (one list per gain), ``state`` its state rows (lists, updated).

The in-process kernels (:mod:`mjopd_ros.core.rollout_kernels`,
:mod:`mjopd_ros.core.chain_rollout`), the closed loop (:mod:`mjopd_ros.core.closed_loop`)
and the node (:mod:`mjopd_ros.nodes.pd_controller`) compute their commands only through
this module, so a rollout through the graph equals the in-process one to the last bit.
Saturation belongs to the plant. How to add a type: docs/code-layout.md, "Adding a
controller type".
"""

from dataclasses import dataclass
from typing import Callable

from numba import njit

GAIN_ROWS = ('p', 'i', 'd', 'i_clamp_min', 'i_clamp_max')
"""Rows of a gains matrix ``(len(GAIN_ROWS), n)``: Kp, Ki, Kd and the integral's clamps."""


def pd_law(gains, state, q_des, q, qd_des, qd, dt):
    """
    Return one joint's PD command of Eq. 13 and its (empty) state (docs/design.md section 3).

    ``tau = Kp (q_des - q) + Kd (qd_des - qd)``, ``gains = (Kp, Kd)``.
    """
    kp, kd = gains
    return kp * (q_des - q) + kd * (qd_des - qd), state


def pid_law(gains, state, q_des, q, qd_des, qd, dt):
    """
    Return one joint's PID command and its integral state (docs/design.md section 9).

    control_toolbox's clamp: ``I_k = clip(I_{k-1} + Ki e_k dt, i_clamp_min, i_clamp_max)``
    (the current error included) and ``tau = Kp e + I_k + Kd ed``;
    ``gains = (Kp, Ki, Kd, i_clamp_min, i_clamp_max)``, ``state = (I_{k-1},)``.
    """
    kp, ki, kd, low, high = gains
    e = q_des - q
    ed = qd_des - qd
    integral = min(max(state[0] + ki * e * dt, low), high)
    return kp * e + integral + kd * ed, (integral,)


pd_law_compiled = njit(cache=True)(pd_law)
"""The compiled twin of :func:`pd_law` (the same source)."""
pid_law_compiled = njit(cache=True)(pid_law)
"""The compiled twin of :func:`pid_law` (the same source)."""


def pd_step(gains, state, q_des, q, qd_des, qd, dt):
    """Return every joint's :func:`pd_law` command as a list (``gains``: the Kp and Kd lists)."""
    kp, kd = gains
    return [p * (a - b) + d * (c - e) for p, d, a, b, c, e in zip(kp, kd, q_des, q, qd_des, qd)]


def pid_step(gains, state, q_des, q, qd_des, qd, dt):
    """Return every joint's :func:`pid_law` command; ``state[0]`` (the integrals) updated."""
    kp, ki, kd, low, high = gains
    integral = state[0]
    out = [0.0] * len(kp)
    for j in range(len(kp)):
        e = q_des[j] - q[j]
        ed = qd_des[j] - qd[j]
        value = min(max(integral[j] + ki[j] * e * dt, low[j]), high[j])
        integral[j] = value
        out[j] = kp[j] * e + value + kd[j] * ed
    return out


@dataclass(frozen=True)
class ControllerType:
    """One controller type: its name, gains, state size and law (see the module's docstring)."""

    name: str
    code: int
    gains: tuple
    selected_by: tuple
    state_size: int
    law: Callable
    compiled: Callable
    step: Callable

    @property
    def rows(self):
        """Return the rows of a :data:`GAIN_ROWS` gains matrix this type reads, in order."""
        return tuple(GAIN_ROWS.index(name) for name in self.gains)

    def uses(self, gains):
        """Return True when ``gains`` (``{kind: values}``) ask for this type."""
        return not self.selected_by or any(any(gains[name]) for name in self.selected_by)


PD = ControllerType('pd', 0, ('p', 'd'), (), 0, pd_law, pd_law_compiled, pd_step)
"""Eq. 13 (docs/design.md section 3)."""
PID = ControllerType('pid', 1, ('p', 'i', 'd', 'i_clamp_min', 'i_clamp_max'), ('i',), 1,
                     pid_law, pid_law_compiled, pid_step)
"""PID with control_toolbox's integral clamp (docs/design.md section 9)."""

CONTROLLERS = {kind.name: kind for kind in (PD, PID)}
"""The controller types by name, simplest first; ``code`` is the position in this table."""

MAX_STATE = max(kind.state_size for kind in CONTROLLERS.values())
"""The largest per-joint state of a controller type (rows a kernel keeps for it)."""


def controller(name):
    """Return the :class:`ControllerType` called ``name``."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(f'controller must be one of {", ".join(CONTROLLERS)}, '
                         f'got {name!r}') from None


def select(gains):
    """
    Return the controller type that ``gains`` (``{kind: per-joint values}``) ask for.

    The last type in :data:`CONTROLLERS` with a nonzero gain among its ``selected_by``
    (PID: any Ki), else :data:`PD` (``selected_by`` empty), as the pd_controller node
    chooses its law.
    """
    chosen = PD
    for kind in CONTROLLERS.values():
        if kind.uses(gains):
            chosen = kind
    return chosen


def new_state(n_joints, rows=MAX_STATE):
    """
    Return a zero state for :attr:`ControllerType.step`: ``rows`` lists of ``n_joints`` floats.

    :data:`MAX_STATE` rows serve every type (each reads the rows of its ``state_size``).
    """
    return [[0.0] * n_joints for _ in range(rows)]


@njit(cache=True)
def command_compiled(code, gains, state, row, j, q_des, q, qd_des, qd, dt):
    """
    Return joint ``j``'s command of the type ``code``; its state updated in ``state``.

    ``gains`` is a :data:`GAIN_ROWS` matrix; the type's state is ``state[row:row + size, j]``
    (``state`` an array with :data:`MAX_STATE` rows from ``row`` on: a kernel's per-joint
    state, no slice to make per sample). The branches pass each type's
    :attr:`ControllerType.rows` (a test checks them). Called per joint, with scalars: a
    compiled loop over the joints here, taking the arrays, made the closed loop ~10% slower.
    """
    if code == 1:
        command, new = pid_law_compiled(
            (gains[0, j], gains[1, j], gains[2, j], gains[3, j], gains[4, j]),
            (state[row, j],), q_des, q, qd_des, qd, dt)
        state[row, j] = new[0]
        return command
    command, _ = pd_law_compiled((gains[0, j], gains[2, j]), (), q_des, q, qd_des, qd, dt)
    return command
