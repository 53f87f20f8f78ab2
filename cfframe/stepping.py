"""The second-order time step: kick-drift-kick with a predicted force time and mid-step drift.

The state between steps is ``(x^n, u~^{n-1/2})`` plus the previous step's acceleration
``a^{n-1}`` and step ``dt_{n-1}``.  Everything depends on both x and u~ here: the force
through the shift term ``-d_i N^j u~_j``, gamma_n and h (Eq. 39), the velocity through the
metric at the particle (Eq. 40), and the metric through the momentum source of the shift.
A plain leapfrog (force with the half-step u~, drift with v at the start position) is
therefore only first order.  One step of :class:`Leapfrog`::

    begin(metric_guess)          prepare at x^n; u~^n = u~^{n-1/2} + dt_{n-1}/2 a^{n-1}
                                 (predicted, provisional)
    -- caller: field solve S1 at (x^n, u~^n), metric at x^n, a^n = acceleration(...)
    synchronise(a^n, metric)     u~^n = u~^{n-1/2} + dt_{n-1}/2 a^n (corrected, provisional);
                                 returns v^n (Eq. 40) for the diagnostics and the predictor
    kick(dt_n, a^n)              u~^{n+1/2} = u~^{n-1/2} + (dt_{n-1} + dt_n)/2 a^n (committed)
    predict_midpoint(dt_n, v^n)  x^{n+1/2} = x^n + dt_n/2 v^n (provisional); prepare there
    -- caller: field solve S2 at (x^{n+1/2}, u~^{n+1/2}), metric there,
       v^{n+1/2} = hydro.velocity(metric)
    drift(dt_n, v^{n+1/2})       x^{n+1} = x^n + dt_n v^{n+1/2} (committed)

The predicted u~^n is second-order accurate, so a^n is; the drift is the midpoint rule with
every argument of v at t^{n+1/2} to second order; the kick is the leapfrog's.  Two field
solves per step as before (S1 for the forces, S2 for the drift velocity), and one more
density pass (at the predicted mid-step positions).  With a velocity-independent force and
a metric-independent velocity this is the classic leapfrog.  The scheme holds the
provisional states (``HydroScheme.predict_momenta`` / ``predict_positions``), so the
arrays here follow its storage order through every :meth:`HydroScheme.prepare`.

:func:`evolve_in_metric` runs these steps in a given metric (a function of the particle
positions and time, e.g. a stationary spacetime), for tests that need no field solver.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .interfaces import HydroScheme, MetricAtPoints

__all__ = ["Leapfrog", "evolve_in_metric"]


class Leapfrog:
    """The step sequence of the module docstring for one hydro scheme.

    ``acceleration`` (the last kick's, storage order) and ``dt_prev`` are the integrator's
    state; :meth:`to_tree` / :meth:`from_tree` checkpoint them (bit-identical resume).
    """

    def __init__(self, hydro: HydroScheme):
        self.hydro = hydro
        self.dt_prev = 0.0
        self.acceleration = np.zeros((len(hydro.positions), 3))

    # ---------------------------------------------------------------- checkpoint
    def to_tree(self) -> dict[str, np.ndarray]:
        return {"acceleration": np.array(self.acceleration), "dt_prev": np.array(self.dt_prev)}

    def restore(self, tree: dict[str, np.ndarray]) -> None:
        self.acceleration = np.array(tree["acceleration"], dtype=float)
        self.dt_prev = float(np.asarray(tree["dt_prev"]))
        n = len(self.hydro.positions)
        if self.acceleration.shape != (n, 3):
            raise ValueError(f"checkpoint: integrator acceleration has shape "
                             f"{self.acceleration.shape}, expected {(n, 3)}")

    # ---------------------------------------------------------------- the step
    def _prepare(self, metric_guess: MetricAtPoints) -> None:
        order = self.hydro.prepare(metric_guess)
        if order is not None:
            self.acceleration = self.acceleration[np.asarray(order)]

    def begin(self, metric_guess: MetricAtPoints) -> None:
        """Prepare at x^n and predict u~^n from the last step's acceleration."""
        self._prepare(metric_guess)
        self.hydro.predict_momenta(0.5 * self.dt_prev, self.acceleration)

    def synchronise(self, acceleration: np.ndarray, metric: MetricAtPoints) -> np.ndarray:
        """u~^n corrected with a^n (provisional); returns v^n of Eq. (40) at x^n."""
        self.hydro.predict_momenta(0.5 * self.dt_prev, acceleration)
        return self.hydro.velocity(metric)

    def kick(self, dt: float, acceleration: np.ndarray) -> None:
        """Commit u~^{n+1/2}; a^n becomes the next step's predictor."""
        self.hydro.kick(0.5 * (self.dt_prev + dt), acceleration)
        self.acceleration = np.array(acceleration, dtype=float)

    def predict_midpoint(self, dt: float, velocity: np.ndarray,
                         metric_guess: MetricAtPoints) -> None:
        """Move provisionally to x^{n+1/2} = x^n + dt/2 v^n and prepare there."""
        self.hydro.predict_positions(0.5 * dt, velocity)
        self._prepare(metric_guess)

    def drift(self, dt: float, velocity: np.ndarray) -> None:
        """Commit x^{n+1} = x^n + dt v^{n+1/2}; particles the mirror replaced by their image
        take their acceleration's image too."""
        reflected = self.hydro.drift(dt, velocity)
        if reflected is not None and np.any(reflected):
            self.acceleration = self.acceleration.copy()
            self.acceleration[reflected, 2] = -self.acceleration[reflected, 2]
        self.dt_prev = dt


def evolve_in_metric(hydro: HydroScheme, t_end: float, *,
                     metric: Callable[[np.ndarray, float], MetricAtPoints] | None = None,
                     extra_acceleration: Callable[[float, HydroScheme, MetricAtPoints],
                                                  np.ndarray] | None = None,
                     observe: Callable[..., None] | None = None,
                     dt_fixed: float | None = None, max_steps: int = 10**9) -> int:
    """Advance ``hydro`` to ``t_end`` with :class:`Leapfrog` in a given metric.

    ``metric(positions, t)`` gives the metric at the positions at time t (flat if None);
    ``extra_acceleration(t, hydro, metric_at)`` is added to the scheme's (a back-reaction);
    ``observe(t, hydro, acceleration, velocity)`` sees every synchronised state (u~ and
    ``hydro.state()`` at t).  The step is ``dt_fixed`` or the scheme's CFL step, cut to
    land on ``t_end``.  Returns the number of steps taken.
    """
    def metric_at(t):
        x = np.array(hydro.positions)
        return MetricAtPoints.flat(len(x)) if metric is None else metric(x, t)

    step = Leapfrog(hydro)
    t = 0.0
    guess = metric_at(t)
    steps = 0
    while True:
        step.begin(guess)
        m_at = metric_at(t)
        acc = hydro.acceleration(m_at)
        if extra_acceleration is not None:
            acc = acc + extra_acceleration(t, hydro, m_at)
        v = step.synchronise(acc, m_at)
        if observe is not None:
            observe(t, hydro, acc, v)
        if t >= t_end * (1 - 1e-12) or steps >= max_steps:
            return steps
        dt = dt_fixed if dt_fixed is not None else hydro.timestep(m_at)
        dt = min(dt, t_end - t)
        step.kick(dt, acc)
        step.predict_midpoint(dt, v, m_at)
        m_half = metric_at(t + 0.5 * dt)
        step.drift(dt, hydro.velocity(m_half))
        guess = m_half
        t += dt
        steps += 1
