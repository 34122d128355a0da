"""The Foxglove layout of the live view, ``config/foxglove_layout.json``, written with the
SDK's layout classes (``foxglove.layouts``, the format of the current Foxglove app).

From left to right: both robots' camera images; the world in 3D (the simulator's
``/simulator/markers``: arena, robots, headings, IR cones, in ``map``, with ``/tf``'s frames)
above a top-down plot of both robots' positions (``<ns>/pose``, x and y in the ``map`` frame,
one point per step); the reward of each trial
(``<ns>/learner/trial``), β and the reward of each step over time (``<ns>/learner/decision``)
and every node's diagnostics. Time is the run's: sim time in lockstep, where the graph runs
much faster than real time, so the time plots follow the last 10 minutes of sim time.

    python -m cr_bringup.foxglove_layout > src/cr_bringup/config/foxglove_layout.json
"""
import json

from cr_bringup.graph import ROBOTS
import foxglove.layouts as fl

#: The layout's file name in cr_bringup's config/.
LAYOUT_FILE = 'foxglove_layout.json'
#: s of the run's time the time plots show.
TIME_WINDOW = 600.0
#: The simulator's markers of the world (cr_sim.views).
MARKERS_TOPIC = '/simulator/markers'
#: One colour per robot, sender first.
COLOURS = ('#1f77b4', '#d62728')


def _robots():
    """(namespace, label, colour) of each robot."""
    return [(ns, f'{ns.strip("/")} ({role})', colour)
            for (ns, _, role), colour in zip(ROBOTS, COLOURS)]


def _column(*panels) -> fl.SplitContainer:
    return fl.SplitContainer(direction='column',
                             items=[fl.SplitItem(content=p) for p in panels])


def _over_time(title: str, field: str) -> fl.PlotPanel:
    """A time plot of ``learner/decision.<field>`` of both robots."""
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f'{ns}/learner/decision.{field}', label=label,
                             color=colour, timestamp_method='receiveTime')
               for ns, label, colour in _robots()],
        x_axis_val='timestamp', time_window_mode='sliding', following_view_width=TIME_WINDOW,
        show_legend=True, legend_display='floating'))


def layout() -> fl.Layout:
    """The live view: cameras, the world in 3D, positions, rewards, β, diagnostics."""
    cameras = _column(*[
        fl.ImagePanel(title=f'{label} camera', config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=f'{ns}/camera/image_raw')))
        for ns, label, _ in _robots()])
    positions = fl.PlotPanel(title='positions (map frame, m)', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f'{ns}/pose.pose.position.y',
                             x_value_path=f'{ns}/pose.pose.position.x', label=label,
                             color=colour, show_line=False, line_size=1.0)
               for ns, label, colour in _robots()],
        x_axis_val='custom', axis_scales_mode='lockedScales', x_axis_label='x (m)',
        y_axis_label='y (m)', show_legend=True, legend_display='floating'))
    world = fl.ThreeDeePanel(title='world (3D)', config=fl.ThreeDeeConfig(
        fixed_frame='map', follow_tf='map', follow_mode='follow-none',
        topics={MARKERS_TOPIC: fl.BaseRendererRosMarkerTopicSettings(visible=True)},
        camera_state=fl.ThreeDeeCameraState(distance=4.5, perspective=True, phi=50.0,
                                            target=(1.25, 1.25, 0.0))))
    trial_reward = fl.PlotPanel(title='reward per trial', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f'{ns}/learner/trial.reward',
                             x_value_path=f'{ns}/learner/trial.trial', label=label,
                             color=colour)
               for ns, label, colour in _robots()],
        x_axis_val='custom', x_axis_label='trial', show_legend=True,
        legend_display='floating'))
    learning = _column(trial_reward, _over_time('β (decisions)', 'beta'),
                       _over_time('reward per step (decisions)', 'reward'))
    diagnostics = fl.DiagnosticsSummaryPanel(
        title='diagnostics',
        config=fl.DiagnosticsSummaryConfig(topic_to_render='/diagnostics', sort_by_level=True))
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1, content=cameras),
        fl.SplitItem(proportion=2, content=_column(world, positions)),
        fl.SplitItem(proportion=2, content=learning),
        fl.SplitItem(proportion=1, content=diagnostics)]))


def layout_json() -> str:
    """The layout as the file holds it (indented JSON)."""
    return json.dumps(json.loads(layout().to_json()), indent=2, ensure_ascii=False) + '\n'


if __name__ == '__main__':
    print(layout_json(), end='')
