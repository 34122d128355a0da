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

The colony's (:func:`colony_layout`, ``config/foxglove_colony_layout.json`` for 4 robots):
the first robots' cameras (what each robot's vision looks at: the robot and the pack it
sees), the colony in 3D (``/colony/markers``: robots coloured by their batteries, the packs, a line
between each recent mating's partners), every robot's battery over time
(``<ns>/battery_state.percentage``), who mated with whom (each robot's MATED events: the
partner's index by step), the population and the diagnostics::

    python -m cr_bringup.foxglove_layout --colony 4 > \
        src/cr_bringup/config/foxglove_colony_layout.json
"""
import json
import sys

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
#: The colony's layout file (4 robots) and its markers (cr_colony.markers).
COLONY_LAYOUT_FILE = 'foxglove_colony_layout.json'
COLONY_MARKERS_TOPIC = '/colony/markers'
#: The colony robots whose cameras the layout shows (the first ones).
CAMERAS_SHOWN = 4
#: Colours of a colony's robots, in turn.
PALETTE = ('#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b', '#e377c2',
           '#7f7f7f', '#bcbd22', '#17becf')


def _robots():
    """(namespace, label, colour) of each robot."""
    return [(ns, f'{ns.strip("/")} ({role})', colour)
            for (ns, _, role), colour in zip(ROBOTS, COLOURS)]


def _column(*panels) -> fl.SplitContainer:
    return fl.SplitContainer(direction='column',
                             items=[fl.SplitItem(content=p) for p in panels])


def _diagnostics() -> fl.DiagnosticsSummaryPanel:
    return fl.DiagnosticsSummaryPanel(
        title='diagnostics',
        config=fl.DiagnosticsSummaryConfig(topic_to_render='/diagnostics', sort_by_level=True))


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
    diagnostics = _diagnostics()
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1, content=cameras),
        fl.SplitItem(proportion=2, content=_column(world, positions)),
        fl.SplitItem(proportion=2, content=learning),
        fl.SplitItem(proportion=1, content=diagnostics)]))


def colony_layout(robots: int = 4, arena: float = 2.0) -> fl.Layout:
    """The colony's live view (module doc) for ``robots`` robots in an arena of side
    ``arena`` m.
    """
    names = [(f'/cr{i + 1}', PALETTE[i % len(PALETTE)]) for i in range(robots)]
    world = fl.ThreeDeePanel(title='colony (3D)', config=fl.ThreeDeeConfig(
        fixed_frame='map', follow_tf='map', follow_mode='follow-none',
        topics={COLONY_MARKERS_TOPIC: fl.BaseRendererRosMarkerTopicSettings(visible=True)},
        camera_state=fl.ThreeDeeCameraState(distance=2.0 * arena, perspective=True, phi=50.0,
                                            target=(0.5 * arena, 0.5 * arena, 0.0))))
    batteries = fl.PlotPanel(title='battery (energy, 0..1)', config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f'{ns}/battery_state.percentage', label=ns.strip('/'),
                             color=colour, timestamp_method='headerStamp')
               for ns, colour in names],
        x_axis_val='timestamp', time_window_mode='sliding', following_view_width=TIME_WINDOW,
        show_legend=True, legend_display='floating'))
    partners = [fl.PlotSeries(value=f'{ns}/colony/event{{kind==1}}.other',
                              x_value_path=f'{ns}/colony/event{{kind==1}}.step',
                              label=ns.strip('/'), color=colour, show_line=False)
                for ns, colour in names]
    mated = fl.PlotPanel(title='who mated with whom (partner index by step)',
                         config=fl.PlotConfig(
                             paths=partners, x_axis_val='custom', x_axis_label='step',
                             y_axis_label='partner (0 = /cr1)', show_legend=True,
                             legend_display='floating'))
    population = fl.RawMessagesPanel(title='population', config=fl.RawMessagesConfig(
        topic_path='/colony/population'))
    diagnostics = _diagnostics()
    cameras = _column(*[
        fl.ImagePanel(title=f'{ns.strip("/")} camera', config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=f'{ns}/camera/image_raw')))
        for ns, _ in names[:CAMERAS_SHOWN]])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1, content=cameras),
        fl.SplitItem(proportion=2, content=world),
        fl.SplitItem(proportion=2, content=_column(batteries, mated)),
        fl.SplitItem(proportion=1, content=_column(population, diagnostics))]))


def layout_json(robots: int = 0) -> str:
    """The layout as the file holds it (indented JSON): the mating task's, or with
    ``robots`` the colony's of that many robots (its arena as the colony's configuration
    gives it).
    """
    if robots:
        from cr_evolution.config import load
        from cr_sim.colony import arena_side
        config = load(sets=[f'colony.robots={robots}'])
        chosen = colony_layout(robots, arena_side(robots, config['colony.area_per_robot'],
                                                  config['world.body_radius']))
    else:
        chosen = layout()
    return json.dumps(json.loads(chosen.to_json()), indent=2, ensure_ascii=False) + '\n'


if __name__ == '__main__':
    args = sys.argv[1:]
    print(layout_json(int(args[1]) if args[:1] == ['--colony'] else 0), end='')
