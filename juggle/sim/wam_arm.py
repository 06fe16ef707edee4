"""The MuJoCo arm of a :class:`~juggle.sim.world.World` as the WAM emulator's arm backend.

:class:`WorldArm` is the :class:`~juggle.hardware.wam.ArmBackend` of software in the loop:
the emulated pucks' torques go to the world's actuators, and the position replies read the
world's joints. Stepping stays the world owner's (the sim process's real-time loop, which
also throws balls and records ground truth): :meth:`WorldArm.step` does nothing, so
:meth:`~juggle.hardware.wam.WamEmulator.advance` only runs the safety module's clock and
checks after each physics step.

With a ``clock`` (the run clock, whose time the world's catches up with in steps of
``sim.timestep``), :meth:`WorldArm.joint_state` extrapolates the joints to the clock's present
by up to ``max_lead`` [s]: a real encoder is read at the request, not up to a physics step
before it, and the driver's finite-difference velocity would show that jitter as speed. The
default 5 ms covers a physics step plus the sim loop's sleep and a late wake-up on a loaded
machine (with 2 ms a tenth of the position requests went unanswered); the linear
extrapolation is off by 1/2 qdd lead^2, under 1 mrad at the throws' 50 rad/s^2.
"""

from __future__ import annotations

import numpy as np

from juggle.sim.world import World


class WorldArm:
    """The arm of ``world`` behind the emulated pucks."""

    def __init__(self, world: World, clock=None, max_lead: float = 0.005) -> None:
        self.world = world
        self.clock = clock
        self.max_lead = max_lead
        self.tau = np.zeros(4)

    def lag(self) -> float:
        """How far the world is behind the clock [s] (0 without a clock)."""
        return 0.0 if self.clock is None else self.clock() - self.world.time

    def apply(self, tau: np.ndarray) -> None:
        """Hold joint torques ``tau`` (4,) [N m] for the next physics steps."""
        self.tau = np.array(tau, dtype=float)
        self.world.set_torque(self.tau)

    def step(self, dt: float) -> None:
        """Nothing: the world's owner steps the physics."""

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.joint_state_ago(0.0)

    def joint_state_ago(self, age: float) -> tuple[np.ndarray, np.ndarray]:
        """The joints ``age`` [s] before the clock's present (a request sent that long ago,
        served now), extrapolated from the world's time by at most ``max_lead``: otherwise
        the driver, which stamps a state at its request, sees the serving delay's jitter as
        speed (a 3.5 ms late serve read 8.4 rad/s where the arm moved at 6)."""
        q, qd = self.world.joint_state()
        lead = min(max(self.lag() - age, 0.0), self.max_lead)
        return q + qd * lead, qd

    def set_state(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Put the arm at ``q`` (4,) [rad] with velocity ``qd`` (default at rest)."""
        import mujoco

        d = self.world.data
        d.qpos[:4] = q
        d.qvel[:4] = 0.0 if qd is None else qd
        mujoco.mj_forward(self.world.model, d)


__all__ = ["WorldArm"]
