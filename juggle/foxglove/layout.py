"""The Foxglove app layout of a juggling run: a 3D panel, plots and the run's log.

Built with the SDK's layout types; ``docs/foxglove/juggle-layout.json`` is
:func:`layout_json` (``python -m juggle.foxglove.layout > docs/foxglove/juggle-layout.json``,
and a test keeps them equal). Import it in the app (``Layouts > Import from file``), then open
an exported MCAP file or connect to ``juggle run --foxglove``.

Left: the 3D scene in the world frame, seen from beside the arm. Right, in tabs: the joints
(positions, velocities, commanded and applied torques of J1..J4), tracking (the controller's
tracking error, the tracker's error against ground truth), the planner (solve times, slack);
below them the log (supervisor, tracker, throws).
"""

from __future__ import annotations

import json

from foxglove import layouts as fl

from juggle.foxglove.topics import JOINTS

COLORS = ("#4e79a7", "#f28e2b", "#59a14f", "#e15759")  # J1..J4
SCENE = ("/scene/arm", "/scene/setting", "/balls/truth", "/balls/tracks", "/balls/touchdowns",
         "/plan/scene")


def _joint_plot(title: str, path: str, unit: str) -> fl.PlotPanel:
    """One series per joint of the array field ``path`` (``/topic.field``)."""
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{path}[{j}]", label=f"{n} {unit}", color=COLORS[j],
                            timestamp_method="receiveTime")
               for j, n in enumerate(JOINTS)],
        show_legend=True, legend_display="top"))


def _plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=v, label=label, timestamp_method="receiveTime")
               for v, label in series], show_legend=True, legend_display="top"))


def build_layout() -> fl.Layout:
    three_d = fl.ThreeDeePanel(title="juggle", config=fl.ThreeDeeConfig(
        follow_tf="world", fixed_frame="world",
        camera_state=fl.ThreeDeeCameraState(distance=4.5, perspective=True, phi=65.0,
                                           theta_offset=200.0, target=(0.6, 0.0, 1.2)),
        topics={t: fl.BaseRendererSceneUpdateTopicSettings(visible=True) for t in SCENE}))
    joints = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=_joint_plot("joint positions", "/arm/control.q", "[rad]")),
        fl.SplitItem(content=_joint_plot("joint velocities", "/arm/control.qd", "[rad/s]")),
        fl.SplitItem(content=_joint_plot("commanded torque", "/arm/control.tau", "[N m]")),
        fl.SplitItem(content=_joint_plot("applied torque (simulation)",
                                        "/arm/applied.tau_applied", "[N m]")),
    ])
    tracking = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=_joint_plot("tracking error q_ref - q", "/arm/tracking_error.q_error",
                                        "[rad]")),
        fl.SplitItem(content=_plot("tracker error against ground truth [m]", [
            ("/tracking/errors.max", "max"), ("/tracking/errors.mean", "mean")])),
    ])
    planner = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=_plot("planner solve time [ms]", [
            ("/planner/solves.solve_ms", "solve"),
            ("/planner/solves.latency_ms", "start offset")])),
        fl.SplitItem(content=_plot("clearance slack [m]", [
            ("/planner/solves.slack", "thrown ball"),
            ("/planner/solves.funnel_slack", "funnel")])),
        fl.SplitItem(content=_plot("control period error [us]", [
            ("/arm/control.period_err_us", "period error")])),
    ])
    tabs = fl.TabContainer(tabs=[fl.TabItem(title="joints", content=joints),
                                fl.TabItem(title="tracking", content=tracking),
                                fl.TabItem(title="planner", content=planner)])
    log = fl.LogPanel(title="log", config=fl.LogConfig(topic_to_render="/log", show_name=True))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=tabs), fl.SplitItem(proportion=1, content=log)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(proportion=2, content=right)]))


def layout_json() -> str:
    """The layout as the app's JSON, indented (ends with a newline)."""
    return json.dumps(json.loads(build_layout().to_json()), indent=1) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
