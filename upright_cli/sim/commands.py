"""The joint commands sent to the robot, kept inside its limits (docs/design.md §Commands and
their guard).

As in the paper the plan's jerk u is integrated into the commands (``q, v, a``, each (nq,)) at
every physics step h [s]: ``q += h v + h²/2 a + h³/6 u``, ``v += h a + h²/2 u``, ``a += h u``.
Two guards stand between the plan and the robot, as a robot's driver would:

- **Limits.** After each step the commanded velocity and acceleration are held inside the
  robot's limits (|v| ≤ v_max, |a| ≤ a_max) and the position inside its range; where a velocity
  is held, an acceleration pushing it further is zeroed, and a joint that reaches the end of
  its range stops there (velocity and acceleration zeroed). A velocity at its limit still
  accelerating outward is a state no plan can start from (its node-1 bound would need more
  than the jerk limit), so the next update would fail. A plan bounds its
  states at the nodes only, so between nodes a nominal run's commands may pass a limit by a few
  tenths of a percent; a plan integrated onto commands it was not made from (a late plan, a
  tracking lag) can pass it by any amount.
- **Braking.** When no plan covers the present (every update since the last good one failed,
  for longer than the horizon), the commands do not coast on: each joint brakes to rest,
  ``a_ref = clip(−v / τ_v, ±a_max)``, ``u = clip((a_ref − a) / τ_a, ±j_max)``, with
  ``τ_a = a_max / j_max`` and ``τ_v = max(v_max / a_max, 4 τ_a)`` (the acceleration loop four
  times faster than the velocity loop: no overshoot). From rest this gives u = 0, so the
  commands before the first plan are unchanged.
"""

from __future__ import annotations

import copy

import numpy as np


class Commands:
    """The robot's commands and the guards between them and a plan.

    q0: the robot's joint positions at the start, shape (nq,) (commands start at rest there)
    limits: the robot's :class:`~upright_cli.robot.Limits` (q_min, q_max, v_max, a_max, j_max,
        each (nq,))
    h: physics step [s]
    """

    def __init__(self, q0: np.ndarray, limits, h: float):
        self.q = np.array(q0, dtype=float)
        self.v = np.zeros_like(self.q)
        self.a = np.zeros_like(self.q)
        self.h, self.lim = h, limits
        self._tau_a = limits.a_max / limits.j_max
        self._tau_v = np.maximum(limits.v_max / limits.a_max, 4 * self._tau_a)
        self.limited_steps = 0  # physics steps in which a guard held a command at a limit
        self.braking_steps = 0  # physics steps braked for want of a plan

    def copy(self) -> Commands:
        """An independent copy (to predict with: stepping it leaves this one as it is)."""
        c = copy.copy(self)
        c.q, c.v, c.a = self.q.copy(), self.v.copy(), self.a.copy()
        return c

    def ahead(self, U: np.ndarray) -> Commands:
        """The commands after physics steps with the jerks U (K, nq), this one unchanged.

        Where no limit is met on the way this is the closed form of the K steps (a_j, v_j, q_j
        as running sums of the steps' increments: the polynomial :meth:`step` computes, to
        rounding); otherwise the steps are taken one by one, through the guard.
        """
        h, lim = self.h, self.lim
        A = self.a + h * np.cumsum(U, axis=0)  # after each step
        A_prev = np.vstack([self.a, A[:-1]])
        V = self.v + h * np.cumsum(A_prev, axis=0) + h * h / 2 * np.cumsum(U, axis=0)
        V_prev = np.vstack([self.v, V[:-1]])
        Q = self.q + h * np.cumsum(V_prev, axis=0) + h * h / 2 * np.cumsum(A_prev, axis=0) \
            + h**3 / 6 * np.cumsum(U, axis=0)
        c = self.copy()
        inside = (np.all(np.abs(A) <= lim.a_max) and np.all(np.abs(V) < lim.v_max)
                  and np.all((Q >= lim.q_min) & (Q <= lim.q_max)))
        if inside:
            c.q, c.v, c.a = Q[-1], V[-1], A[-1]
        else:
            for u in U:
                c.step(u)
        return c

    def brake_jerk(self) -> np.ndarray:
        """The jerk (nq,) that brings every joint to rest within its limits (see module docstring)."""
        lim = self.lim
        a_ref = np.clip(-self.v / self._tau_v, -lim.a_max, lim.a_max)
        return np.clip((a_ref - self.a) / self._tau_a, -lim.j_max, lim.j_max)

    def step(self, u: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """One physics step with the plan's jerk u (nq,), or braking when u is None; returns the
        jerk used and whether a guard held a command at a limit."""
        if u is None:
            u = self.brake_jerk()
            self.braking_steps += 1
        h, lim = self.h, self.lim
        q = self.q + h * self.v + h * h / 2 * self.a + h**3 / 6 * u
        v = self.v + h * self.a + h * h / 2 * u
        a = self.a + h * u
        limited = False
        if np.any(np.abs(a) > lim.a_max):
            a, limited = np.clip(a, -lim.a_max, lim.a_max), True
        fast = np.abs(v) >= lim.v_max
        pushed = fast & (a * v > 0)
        if pushed.any() or np.any(np.abs(v) > lim.v_max):  # held at its limit and not pushed further
            a = np.where(pushed, 0.0, a)
            v, limited = np.clip(v, -lim.v_max, lim.v_max), True
        out = (q < lim.q_min) | (q > lim.q_max)
        if out.any():  # a joint that reached its end stops there
            q = np.clip(q, lim.q_min, lim.q_max)
            v, a, limited = np.where(out, 0.0, v), np.where(out, 0.0, a), True
        self.q, self.v, self.a = q, v, a
        self.limited_steps += limited
        return u, limited
