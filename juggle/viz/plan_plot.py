"""A picture of one plan: joints, funnel, and the margins of the carry and the clean release.

Panels over time, with the catch t_TD and the release t_TO marked:

1. joint angles q [rad] with their limits;
2. joint speeds qd as a fraction of the speed limits;
3. funnel height z [m] (with the catch plane) and funnel speed |xd| [m/s];
4. carry margin ``(xdd - g) . e_h - need`` [m/s^2] over the carry (>= 0: the ball stays
   seated; ``need`` is a_min up to the last carry knot, then 0, where the specific force falls
   to zero at the release as the dense check has it), and the torque use
   ``max |tau| / tau_max`` over carry and release window;
5. cone margin ``alpha - angle(ball - funnel, e_h)`` [deg] over the release window, against
   the time after the release [ms] (>= 0: the ball leaves cleanly).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.planning.planner import Plan
from juggle.planning.problem import PlannerSettings
from juggle.planning.verify import carry_requirement
from juggle.tracking.ballistics import GRAVITY


def plan_series(plan: Plan, settings: PlannerSettings, kin: Kinematics, dyn: Dynamics,
                step: float = 0.002) -> dict[str, np.ndarray]:
    """Dense samples of one plan for plotting or export: time (T,) and the quantities above."""
    traj = plan.trajectory
    if traj is None:
        raise ValueError("a failed plan has no trajectory to plot")
    t = np.arange(traj.t_start, traj.t_end + 1e-9, step)
    q, qd, qdd, _ = traj.sample_many(t)
    states = [kin.state(q[i], qd[i], qdd[i]) for i in range(t.size)]
    x = np.array([s.x for s in states])
    xd = np.array([s.xd for s in states])
    carry = np.full(t.size, np.nan)
    cone = np.full(t.size, np.nan)
    torque = np.full(t.size, np.nan)
    t_td, t_to = traj.t_catch, traj.t_release
    alpha = np.degrees(np.arccos(settings.cos_cone))
    assert plan.release is not None
    x0, v0 = plan.release
    need = carry_requirement(t, traj, settings)
    for i, ti in enumerate(t):
        s = states[i]
        if t_td <= ti < t_to:
            carry[i] = float((s.xdd - GRAVITY) @ s.axis) - need[i]
        if t_to < ti <= t_to + settings.cone_time + 1e-9:
            tau = ti - t_to
            d = x0 + v0 * tau + 0.5 * GRAVITY * tau * tau - s.x
            ang = np.degrees(np.arccos(np.clip(d @ s.axis / max(np.linalg.norm(d), 1e-12),
                                               -1.0, 1.0)))
            cone[i] = alpha - ang
        if t_td <= ti <= t_to + settings.cone_time + 1e-9:
            torque[i] = float(np.max(np.abs(dyn.inverse(q[i], qd[i], qdd[i]))
                                     / settings.limits.tau_max))
    return {"t": t, "q": q, "qd": qd, "x": x, "xd": xd, "carry": carry, "cone": cone,
            "torque": torque}


def plot_plan(plan: Plan, settings: PlannerSettings, kin: Kinematics, dyn: Dynamics,
              path: str | Path, catch_z: float | None = None) -> Path:
    """Write the figure of ``plan`` to ``path`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = plan_series(plan, settings, kin, dyn)
    traj = plan.trajectory
    assert traj is not None
    lim = settings.limits
    t = s["t"]
    fig, axes = plt.subplots(5, 1, figsize=(8.0, 11.0))
    for ax in axes[1:4]:
        ax.sharex(axes[0])
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(4):
        axes[0].plot(t, s["q"][:, j], color=colors[j], label=f"J{j + 1}")
        axes[0].axhline(lim.q_min[j], color=colors[j], ls=":", lw=0.8)
        axes[0].axhline(lim.q_max[j], color=colors[j], ls=":", lw=0.8)
        axes[1].plot(t, s["qd"][:, j] / lim.qd_max[j], color=colors[j])
    axes[0].set_ylabel("q [rad]")
    axes[0].legend(loc="upper right", ncol=4, fontsize=8)
    axes[1].axhline(1.0, color="k", ls=":", lw=0.8)
    axes[1].axhline(-1.0, color="k", ls=":", lw=0.8)
    axes[1].set_ylabel("qd / limit")
    axes[2].plot(t, s["x"][:, 2], color=colors[0], label="height z [m]")
    if catch_z is not None:
        axes[2].axhline(catch_z, color=colors[0], ls=":", lw=0.8)
    ax2 = axes[2].twinx()
    ax2.plot(t, np.linalg.norm(s["xd"], axis=1), color=colors[1], label="speed |xd| [m/s]")
    axes[2].set_ylabel("funnel z [m]")
    ax2.set_ylabel("|xd| [m/s]")
    lines = [ln for ln in axes[2].get_lines() + ax2.get_lines()
             if not str(ln.get_label()).startswith("_")]
    axes[2].legend(lines, [ln.get_label() for ln in lines], loc="upper left", fontsize=8)
    axes[3].plot(t, s["carry"], color=colors[2], label="carry margin [m/s^2]")
    axes[3].axhline(0.0, color="k", ls=":", lw=0.8)
    axes[3].set_ylabel("carry margin\n[m/s^2]")
    ax3 = axes[3].twinx()
    ax3.plot(t, s["torque"], color=colors[4], label="max |tau| / limit")
    ax3.set_ylim(0.0, 1.05)
    ax3.set_ylabel("torque / limit")
    lines = axes[3].get_lines()[:1] + ax3.get_lines()
    axes[3].legend(lines, [ln.get_label() for ln in lines], loc="upper left", fontsize=8)
    axes[3].set_xlabel("time [s]")
    window = np.isfinite(s["cone"])
    axes[4].plot(1e3 * (t[window] - traj.t_release), s["cone"][window], color=colors[3],
                 marker=".", ms=4)
    axes[4].axhline(0.0, color="k", ls=":", lw=0.8)
    axes[4].set_ylabel("cone margin [deg]")
    axes[4].set_xlabel("time after the release [ms]")
    axes[4].set_xlim(0.0, 1e3 * settings.cone_time)
    axes[4].grid(alpha=0.3)
    for ax in axes[:4]:
        for tk in (traj.t_catch, traj.t_release):
            ax.axvline(tk, color="0.5", lw=0.8)
        ax.grid(alpha=0.3)
    axes[0].text(traj.t_catch, axes[0].get_ylim()[1], " catch", va="top", fontsize=8)
    axes[0].text(traj.t_release, axes[0].get_ylim()[1], " release", va="top", fontsize=8)
    st = plan.stats
    fig.suptitle(f"plan: {plan.status}, {st.iterations} SQP iterations, cost {st.cost:.1f}, "
                 f"{1e3 * st.total_time:.0f} ms")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
