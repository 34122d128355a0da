"""The one validated configuration of an experiment: every value the paper leaves open or
states loosely, with the paper's value where it gives one, our default, a range and a reason.

A configuration is a YAML mapping of sections (``world:``, ``camera:``, ... as in
:data:`ENTRIES`) holding any subset of the keys, plus ``--set key=value`` overrides
(``--set learner.alpha=0.2``). :func:`load` refuses an unknown key or a value out of its range
before anything runs, naming the key and its range. ``profile: hardware`` starts from the
hardware-like values (:data:`PROFILES`) instead of the simulation ones; the file's own values
and the overrides come on top. The batch engine (:meth:`Config.task`, :meth:`Config.learners`),
the sweep and the node graph (:meth:`Config.graph_parameters`) are all built from the same
validated :class:`Config`, so a configuration runs unchanged in both.

``python -m cr_sim.config [FILE] [--set KEY=VALUE]`` prints a configuration as commented YAML;
``--table`` prints the table of every entry (docs/configuration.md is that table).
"""
from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
import hashlib
import json
import math
import sys
from typing import Any, Mapping, Optional, Sequence

from cr_common.robots import MAX_WHEEL_SPEED, MAX_WHEEL_SPEED_RANGE, STEP_SECONDS, WHEEL_BASE
from cr_learner.config import CHOICES, LearnerConfig, RANGES
import yaml

PI = math.pi


@dataclass(frozen=True)
class Entry:
    """One value of the configuration."""

    key: str                       #: section.name
    default: Any                   #: our default (the simulation profile)
    paper: Optional[str]           #: what the paper says, or None where it is silent
    low: Any = None                #: range [low, high] of a number ...
    high: Any = None
    choices: tuple = ()            #: ... or the allowed values
    unit: str = ''
    reason: str = ''

    @property
    def kind(self) -> type:
        return type(self.default)

    def check(self, value: Any) -> Any:
        """``value`` converted to the entry's type; ValueError naming the key and its range."""
        if self.choices:
            if value not in self.choices:
                raise ValueError(f'{self.key}: must be one of {list(self.choices)}, got {value!r}')
            return value
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f'{self.key}: must be true or false, got {value!r}')
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'{self.key}: must be a number in [{self.low}, {self.high}], '
                             f'got {value!r}')
        if self.kind is int and not float(value).is_integer():
            raise ValueError(f'{self.key}: must be an integer in [{self.low}, {self.high}], '
                             f'got {value!r}')
        value = self.kind(value)
        if not (math.isfinite(value) and self.low <= value <= self.high):
            raise ValueError(f'{self.key}: must be in [{self.low}, {self.high}]'
                             f'{" " + self.unit if self.unit else ""}, got {value!r}')
        return value

    def describe_range(self) -> str:
        if self.choices:
            return ', '.join(str(c) for c in self.choices)
        if self.kind is bool:
            return 'true, false'
        return f'[{_fmt(self.low)}, {_fmt(self.high)}]'


def _fmt(v) -> str:
    if isinstance(v, float):
        for name, x in (('pi', PI), ('pi/2', PI / 2), ('pi/3', PI / 3), ('pi/4', PI / 4),
                        ('pi/6', PI / 6), ('pi/9', PI / 9), ('pi/10', PI / 10),
                        ('pi/12', PI / 12), ('pi/18', PI / 18), ('pi/36', PI / 36),
                        ('2 pi', 2 * PI)):
            if abs(v - x) < 1e-12:
                return name
        return f'{v:g}'
    return str(v)


_L = LearnerConfig()

ENTRIES: tuple[Entry, ...] = (
    Entry('profile', 'simulation', 'simulation (sec. V-B) and hardware (sec. V-C)',
          choices=('simulation', 'hardware'),
          reason='hardware starts from the hardware-like values of PROFILES'),
    # -- the world ----------------------------------------------------------------------------
    Entry('world.arena_size', 2.5, None, 1.0, 10.0, unit='m',
          reason='a walled square far larger than the 0.9 m IR range, small enough to meet'),
    Entry('world.wheel_base', WHEEL_BASE, None, 0.05, 0.5, unit='m',
          reason='a 5-step rotate (~72 deg) brings a target from the edge of view to the centre'),
    Entry('world.body_radius', 0.11, 'the CR is about 22 cm long (Fig. 1)', 0.05, 0.3, unit='m',
          reason='bodies are discs that collide with the walls and each other'),
    Entry('world.max_wheel_speed', MAX_WHEEL_SPEED, None, *MAX_WHEEL_SPEED_RANGE, unit='m/s',
          reason="the physical bound of a wheel (Table I's fastest is 0.2): the wheels node "
                 'clips to it, the simulator rejects and counts a command beyond it'),
    # -- the camera ---------------------------------------------------------------------------
    Entry('camera.field_of_view', PI, 'visual angle range approximately [-pi/2, pi/2]',
          PI / 3, 2 * PI, unit='rad', reason="the paper's range, a panoramic image"),
    Entry('camera.face_visible_half_angle', PI / 3, None, PI / 12, PI, unit='rad',
          reason='the red face is on the front of the shell: seen only from in front'),
    Entry('camera.led_visible_half_angle', PI, 'the LED is used to detect the other agent',
          PI / 12, PI, unit='rad', reason='a green LED on top is seen from any bearing'),
    Entry('camera.bearing_noise', 0.0, None, 0.0, 0.5, unit='rad',
          reason="the simulator's vision is 'greatly simplified' (sec. V-C): exact"),
    Entry('camera.scale_noise', 0.0, None, 0.0, 1.0, unit='log scale',
          reason='apparent size noise (the partner seen at distance d/k, k = exp(s n))'),
    Entry('camera.loss_probability', 0.0, 'lost much easier in hardware (sec. V-C)', 0.0, 0.9,
          reason='probability that a frame is blank (vision lost); none in simulation'),
    Entry('camera.image_noise', 0.0, None, 0.0, 50.0, unit='intensity',
          reason='per-pixel Gaussian noise of the rendered images (rendered vision only)'),
    Entry('calibration.reference_distance', 0.9, 'exponential mapping tuned for each robot',
          0.3, 1.5, unit='m',
          reason='the partner distance that gives s = 0.6: the IR range, so that the option '
                 'targets 0.35..0.6 bracket it'),
    # -- the IR link ---------------------------------------------------------------------------
    Entry('ir.half_angle', PI / 9, '[-pi/9, pi/9] in the simulator (Fig. 2)', PI / 36, PI / 2,
          unit='rad', reason="each port must lie within this of the other port's axis"),
    Entry('ir.range', 0.9, 'approximately 900 mm (sec. V-B)', 0.3, 2.0, unit='m',
          reason="port to port, the paper's value"),
    Entry('ir.forward_offset', 0.10, 'the IR port is located in front of the CR', 0.0, 0.2,
          unit='m', reason='on the front of a 22 cm body'),
    Entry('ir.right_offset', 0.025, 'approximately 25 mm to right of the center', -0.1, 0.1,
          unit='m', reason="the paper's value"),
    Entry('ir.success_probability', 1.0, 'deterministic in simulation, somewhat stochastic in '
          'hardware', 0.05, 1.0, reason='per control step and direction, given the geometry'),
    # -- between trials -------------------------------------------------------------------------
    Entry('placement.mode', 'uniform', 'random movements to place the robots in different '
          'positions', choices=('uniform', 'random_moves', 'none'),
          reason='uniform = the outcome of moves long enough; a few moves would leave the robots '
                 'next to success'),
    Entry('placement.moves', 10, None, 1, 1000,
          reason="random Table I moves per robot, for mode 'random_moves'"),
    # -- control ------------------------------------------------------------------------------
    Entry('control.delay', 0.0, 'computational delay 240 ms (Table II, the robot)', 0.0, 1.2,
          unit='s', reason='a chosen command starts this long after its frame; the previous one '
                           'drives until then. The lockstep graph runs whole control steps'),
    Entry('control.receiver_phase', 0.0, 'synchronous in simulation, asynchronous in hardware',
          0.0, 0.19, unit='s', reason="the receiver's 200 ms cycle this long after the sender's"),
    Entry('trial.max_steps', 5000, None, 10, 10 ** 6, unit='steps',
          reason='a safety cap: a trial that reaches it ends truncated (counted, reported)'),
    # -- the learners ----------------------------------------------------------------------------
    Entry('learner.alpha', _L.alpha, '0.125 (Table II)', *RANGES['alpha'], reason='eq (3)'),
    Entry('learner.gamma', _L.gamma, '0.95 (Table II)', *RANGES['gamma'],
          reason='eqs (4), (5), (8)'),
    Entry('learner.lam', _L.lam, '0.4 (Table II)', *RANGES['lam'], reason='eq (5)'),
    Entry('learner.c_beta', _L.c_beta, '0.05 (Table II)', *RANGES['c_beta'], reason='eq (7)'),
    Entry('learner.beta_max', _L.beta_max, '100 (Table II)', *RANGES['beta_max'],
          reason='eq (7)'),
    Entry('learner.k_beta', _L.k_beta, '5 (Table II)', *RANGES['k_beta'],
          reason='intervals per state dimension of the visit counts of eq (7)'),
    Entry('learner.beta_grid', _L.beta_grid, 'a certain type of state (sec. IV-A)',
          choices=CHOICES['beta_grid'],
          reason='visit counts per state type (face, LED) or shared'),
    Entry('learner.rbf_sigma', float(_L.rbf_sigma), '18 RBFs (Table II)', *RANGES['rbf_sigma'],
          reason='width of the 2 x 3 x 3 normalized Gaussians of eq (2)'),
    Entry('learner.option_timeout', _L.option_timeout, '5 time steps (sec. IV-B)',
          *RANGES['option_timeout'],
          reason='the maximum primitive steps of an option'),
    Entry('learner.loss_reward', _L.loss_reward, '-1 (sec. V-A)', *RANGES['loss_reward'],
          reason='the reward of a loss of all visual information'),
    Entry('learner.loss_reward_mode', _L.loss_reward_mode, 'receives a -1 reward (sec. V-A)',
          choices=CHOICES['loss_reward_mode'],
          reason='once per loss, or again at every step of the search that follows'),
    Entry('learner.loss_terminal', _L.loss_terminal, None,
          reason='a loss ends the episode (no bootstrap); else the search is one long '
                 'transition'),
    Entry('learner.trace_reset_on_loss', _L.trace_reset_on_loss, None,
          reason='a loss resets the eligibility traces (else they decay through it)'),
    Entry('learner.search', _L.search, 'rotates the CR in random direction (sec. V-A)',
          choices=CHOICES['search'], reason='the hand-coded search while nothing is seen'),
    Entry('partner.policy', _L.policy, None, choices=CHOICES['policy'],
          reason="the receiver's policy: learning (the paper), frozen after N trials, or "
                 'uniformly random (isolates "macros make a learner predictable")'),
    Entry('partner.freeze_after', _L.freeze_after, None, *RANGES['freeze_after'],
          reason="trials the receiver learns before a 'frozen' policy freezes"),
)
_BY_KEY = {e.key: e for e in ENTRIES}

#: The world of a colony (``cr_sim.colony``): N robots, battery packs and energy. Not part of
#: the mating task's configuration; ``cr_evolution.config`` loads them with its own keys
#: (``load(..., extra=...)``), each value argued in docs/configuration.md.
COLONY_ENTRIES: tuple[Entry, ...] = (
    Entry('colony.robots', 10, None, 2, 200, unit='robots',
          reason='a colony of N bodies in one arena; 2 is the mating task'),
    Entry('colony.area_per_robot', 1.0, None, 0.5, 20.0, unit='m^2',
          reason='the arena side is sqrt(N x this): the density stays fixed as N grows'),
    Entry('colony.batteries_per_robot', 0.5, None, 0.05, 5.0,
          reason='battery packs in the arena per robot (at least one)'),
    Entry('colony.battery_radius', 0.03, None, 0.01, 0.1, unit='m',
          reason='a small cylinder on the floor, seen as a blue blob'),
    Entry('colony.battery_height', 0.06, None, 0.01, 0.2, unit='m',
          reason='below the camera (0.12 m): seen from above the horizon'),
    Entry('colony.pack_bearing', 'centre', None, choices=('centre', 'blob'),
          reason="a pack's bearing: its centre's, or its blob's centroid's, what a camera "
                 "image gives (the colony's graph, whose robots see through cameras)"),
    Entry('colony.battery_reference_distance', 1.0, None, 0.2, 3.0, unit='m',
          reason='the battery distance that gives size state 0.6, as the partner face at 0.9 m'),
    Entry('colony.capture_half_angle', PI / 3, None, PI / 12, PI, unit='rad',
          reason='a pack is captured by the front of the body (the mouth of the real CR)'),
    Entry('colony.vision_range', 2.0, None, 0.5, 10.0, unit='m',
          reason='beyond 2 m the LED is about 1 pixel wide in the 160-pixel panorama'),
    Entry('colony.initial_energy', 1.0, None, 0.01, 1.0,
          reason='energy of the first agents, a fraction of a full battery'),
    Entry('colony.drain_per_second', 1.0 / 3600.0, None, 0.0, 0.1, unit='1/s',
          reason='an idle robot lives one hour on a full battery'),
    Entry('colony.drain_per_metre', 0.002, None, 0.0, 1.0, unit='1/m',
          reason='wheel work: 500 m of driving (about 1 h at full speed) costs a battery'),
    Entry('colony.capture_energy', 0.3, None, 0.0, 1.0,
          reason='energy refilled by one pack (capped at a full battery)'),
    Entry('colony.mating_cost', 0.05, None, 0.0, 1.0,
          reason='energy each parent pays for an offspring'),
    Entry('colony.mating_refractory', 1500, None, 0, 1000000, unit='steps',
          reason='5 min after a mating before the same robot mates again: at most one '
                 'offspring per parent per 5 min, so that survival, not only mating, counts'),
)

#: The hardware-like profile (sec. V-C), each value argued in docs/configuration.md. The delay
#: is Table II's and the vision noise is argued; the rest was fitted to the paper's with-macro
#: hardware run only (``python -m cr_study.calibrate``; studies/hardware/calibration/, search
#: trial 120 chosen on other seeds, rounded), within the ranges of cr_study.calibrate.PARAMETERS.
PROFILES: dict[str, dict[str, Any]] = {
    'simulation': {},
    'hardware': {
        'control.delay': 0.24,             # Table II: the robot's computational delay
        'camera.bearing_noise': 0.02,      # about one pixel of the 160-pixel panorama
        'camera.scale_noise': 0.1,         # the blob area varies by about 20 %
        # fitted (range searched):
        'control.receiver_phase': 0.13,    # asynchronous robots [0, 0.19] s
        'camera.loss_probability': 0.015,  # "lose visual state information much easier" [0, 0.05]
        'ir.half_angle': 0.72,             # "wider angle range in the hardware" [pi/9, pi/3]
        'ir.range': 0.72,                  # [0.6, 1.5] m
        'ir.success_probability': 0.99,    # "somewhat stochastic" [0.2, 1]
        'world.arena_size': 1.57,          # not given [1.5, 4] m
        'calibration.reference_distance': 1.15,   # "tuned for each robot" [0.6, 1.2] m
    },
}


class Config(Mapping):
    """A validated configuration: a read-only mapping of every key of :data:`ENTRIES`."""

    def __init__(self, values: Mapping[str, Any], extra: Sequence[Entry] = ()):
        self._values = dict(values)
        self._extra = tuple(extra)

    def __getitem__(self, key: str) -> Any:
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def replace(self, **changes) -> 'Config':
        """A copy with ``changes`` (keys with dots written with '__': world__arena_size)."""
        return load(sets=[f'{k.replace("__", ".")}={json.dumps(v)}' for k, v in changes.items()],
                    base=self, extra=self._extra)

    def changed(self) -> dict:
        """The values that differ from the defaults."""
        by_key = _entries(self._extra)
        return {k: v for k, v in self._values.items() if v != by_key[k].default}

    def to_dict(self) -> dict:
        """Nested sections, as the YAML file has them."""
        out: dict = {}
        for key, value in self._values.items():
            if '.' in key:
                section, name = key.split('.', 1)
                out.setdefault(section, {})[name] = value
            else:
                out[key] = value
        return out

    def digest(self) -> str:
        """SHA-256 of the values (a cell of a sweep is keyed by it and the code version)."""
        return hashlib.sha256(json.dumps(self._values, sort_keys=True).encode()).hexdigest()

    # -- what each part of the system is built from ---------------------------------------------
    def task(self, vision: str = 'analytic'):
        """The world side of an experiment (``cr_sim.trial.TaskConfig``)."""
        from cr_ir_link.geometry import IrProfile
        from cr_sim.camera import calibrated_a0, CameraConfig
        from cr_sim.trial import TaskConfig, Timing
        from cr_sim.world import WorldConfig
        v = self._values
        world = WorldConfig(arena_size=v['world.arena_size'], body_radius=v['world.body_radius'],
                            wheel_base=v['world.wheel_base'],
                            max_wheel_speed=v['world.max_wheel_speed'],
                            placement=v['placement.mode'],
                            placement_moves=v['placement.moves'])
        camera = CameraConfig(
            body_radius=v['world.body_radius'], arena_size=v['world.arena_size'],
            horizontal_fov=v['camera.field_of_view'],
            face_visible_half_angle=v['camera.face_visible_half_angle'],
            led_visible_half_angle=v['camera.led_visible_half_angle'],
            bearing_noise_std=v['camera.bearing_noise'], scale_noise_std=v['camera.scale_noise'],
            loss_probability=v['camera.loss_probability'], noise_std=v['camera.image_noise'],
            a0=None)
        a0 = calibrated_a0(camera, v['calibration.reference_distance'])
        camera = dataclasses.replace(camera, a0=a0)
        ir = IrProfile(emit_half_angle=v['ir.half_angle'], accept_half_angle=v['ir.half_angle'],
                       max_range=v['ir.range'], success_probability=v['ir.success_probability'],
                       forward_offset=v['ir.forward_offset'], right_offset=v['ir.right_offset'])
        timing = Timing(phase=(0.0, v['control.receiver_phase']),
                        delay=(v['control.delay'], v['control.delay']))
        return TaskConfig(world=world, camera=camera, ir=ir, timing=timing,
                          max_steps_per_trial=v['trial.max_steps'], vision=vision)

    def learners(self, use_macros: bool) -> tuple[LearnerConfig, LearnerConfig]:
        """(sender, receiver) of a condition; the receiver is the sender's partner."""
        v = self._values
        common = {name.split('.', 1)[1]: value for name, value in v.items()
                  if name.startswith('learner.')}
        common['use_macros'] = use_macros
        sender = LearnerConfig.from_dict({**common, 'role': 'sender'})
        receiver = LearnerConfig.from_dict({**common, 'role': 'receiver',
                                            'policy': v['partner.policy'],
                                            'freeze_after': v['partner.freeze_after']})
        return sender, receiver

    def graph_parameters(self, mode: str) -> dict:
        """ROS parameters of the node graph: {'simulator': {...}, 'learner': [sender, receiver],
        'vision': {...}, 'wheels': {...}}. ValueError for what ``mode`` cannot run (the
        lockstep graph steps in whole control steps and has no phases).
        """
        v = self._values
        delay = v['control.delay']
        if mode == 'lockstep':
            steps = delay / STEP_SECONDS
            if abs(steps - round(steps)) > 1e-9:
                raise ValueError(f'control.delay: the lockstep graph runs whole control steps '
                                 f'({STEP_SECONDS} s); {delay} s needs --mode realtime')
            if v['control.receiver_phase'] != 0.0:
                raise ValueError('control.receiver_phase: asynchronous robots need '
                                 '--mode realtime')
        task = self.task('rendered')
        sim = {key: value for key, value in v.items()
               if key.split('.')[0] in ('world', 'camera', 'ir', 'placement', 'trial')}
        sim['control.receiver_phase'] = v['control.receiver_phase']
        sender, receiver = self.learners(True)
        learner_keys = ('alpha', 'gamma', 'lam', 'c_beta', 'beta_max', 'k_beta', 'beta_grid',
                        'rbf_sigma', 'option_timeout', 'loss_reward', 'loss_reward_mode',
                        'loss_terminal', 'trace_reset_on_loss', 'search', 'policy',
                        'freeze_after')
        learners = [{k: getattr(c, k) for k in learner_keys} for c in (sender, receiver)]
        for p in learners:
            if mode == 'lockstep':
                p['delay_steps'] = int(round(delay / STEP_SECONDS))
                # a state stamped a step ahead of the learner's clock is refused, never its
                # reference (that would hold the barrier forever): the step is sent again
                p['future_tolerance'] = STEP_SECONDS / 2
            else:
                p['compute_delay'] = delay
        vision = {'a0': float(task.camera.a0), 'fov': v['camera.field_of_view']}
        wheels = {'max_wheel_speed': v['world.max_wheel_speed'],
                  'wheel_base': v['world.wheel_base']}
        if mode == 'lockstep':
            # the simulator holds each step until its command: no watchdog (wheels_node doc)
            wheels['watchdog_timeout'] = 0.0
        return {'simulator': sim, 'learner': learners, 'vision': vision, 'wheels': wheels}


def defaults() -> Config:
    return Config({e.key: e.default for e in ENTRIES})


def parse_set(text: str) -> tuple[str, Any]:
    """``key=value`` (the value read as YAML: numbers, true/false, words) -> (key, value)."""
    if '=' not in text:
        raise ValueError(f'--set needs key=value, got {text!r}')
    key, raw = text.split('=', 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw
    return key.strip(), value


def _flatten(data: Any, where: str) -> dict:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: a configuration is a mapping of sections, got '
                         f'{type(data).__name__}')
    out = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            for name, v in value.items():
                out[f'{key}.{name}'] = v
        else:
            out[str(key)] = value
    return out


def _entries(extra: Sequence[Entry]) -> dict:
    """Every entry by key: :data:`ENTRIES` and ``extra``."""
    return {**_BY_KEY, **{e.key: e for e in extra}} if extra else _BY_KEY


def load(path: Optional[str] = None, sets: Sequence[str] = (), base: Optional[Config] = None,
         data: Optional[Mapping] = None, extra: Sequence[Entry] = ()) -> Config:
    """The validated configuration of a YAML file and ``key=value`` overrides (module doc).

    ``data`` is an already parsed mapping instead of a file; ``base`` a configuration to
    change instead of the defaults; ``extra`` entries beyond :data:`ENTRIES` (a colony's,
    :data:`COLONY_ENTRIES`). ValueError names every bad key, with its range.
    """
    by_key = _entries(extra)
    given = {}
    if path is not None:
        try:
            with open(path) as f:
                given.update(_flatten(yaml.safe_load(f), path))
        except OSError as err:
            raise ValueError(f'{path}: {err.strerror or err}') from None
        except yaml.YAMLError as err:
            raise ValueError(f'{path}: not valid YAML: {err}') from None
    if data is not None:
        given.update(_flatten(data, 'configuration'))
    for text in sets:
        key, value = parse_set(text)
        given[key] = value
    unknown = sorted(k for k in given if k not in by_key)
    if unknown:
        raise ValueError(f'unknown configuration key(s): {", ".join(unknown)} (known: '
                         f'{", ".join(sorted(by_key))})')
    profile = _BY_KEY['profile'].check(
        given.get('profile', base['profile'] if base is not None else 'simulation'))
    if base is not None and 'profile' not in given:
        start = dict(base)
    else:
        start = {e.key: e.default for e in by_key.values()}
        start.update(PROFILES[profile])
        start['profile'] = profile
    errors = []
    for key, value in given.items():
        try:
            start[key] = by_key[key].check(value)
        except ValueError as err:
            errors.append(str(err))
    if errors:
        raise ValueError('; '.join(errors))
    return Config(start, extra)


def to_yaml(config: Optional[Config] = None) -> str:
    """The configuration as YAML, every entry commented with its range and reason."""
    config = config or defaults()
    lines = ['# The configuration of an experiment (cr_study.config). Any subset of these keys',
             '# may be given; the rest take these values.', '']
    section = None
    for e in ENTRIES:
        value = config[e.key]
        if '.' in e.key:
            s, name = e.key.split('.', 1)
            if s != section:
                lines.append(f'{s}:')
                section = s
            indent = '  '
        else:
            name, indent = e.key, ''
        paper = f'; paper: {e.paper}' if e.paper else '; paper: silent'
        lines.append(f'{indent}{name}: {yaml.safe_dump(value).strip().splitlines()[0]}'
                     f'    # {e.describe_range()} {e.unit}{paper}'.rstrip())
    return '\n'.join(lines) + '\n'


def table(entries: Sequence[Entry] = ENTRIES) -> str:
    """The Markdown table of every entry (docs/configuration.md)."""
    rows = ['| key | our default | paper | range | unit | why |', '|---|---|---|---|---|---|']
    for e in entries:
        rows.append(f'| `{e.key}` | {_fmt(e.default)} | {e.paper or "—"} | '
                    f'{e.describe_range()} | {e.unit} | {e.reason} |')
    return '\n'.join(rows)


def config_command(argv: Optional[Sequence[str]], prog: str, description: str, load_config,
                   entries: Sequence[Entry], show) -> int:
    """The command line of a configuration: check a file and ``--set`` overrides with
    ``load_config`` and print the result with ``show``, or print the Markdown table of
    ``entries`` (``--table``). A refused value is one line and exit code 2.
    """
    p = argparse.ArgumentParser(prog=prog, description=description)
    p.add_argument('config', nargs='?', help='a configuration file to check and print')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE')
    p.add_argument('--table', action='store_true', help='the Markdown table of every entry')
    args = p.parse_args(argv)
    if args.table:
        print(table(entries))
        return 0
    try:
        config = load_config(args.config, args.set)
    except ValueError as err:
        print(f'config: {err}', file=sys.stderr)
        return 2
    print(show(config), end='')
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    return config_command(argv, 'config', __doc__.split('\n\n')[0], load, ENTRIES, to_yaml)


if __name__ == '__main__':
    sys.exit(main())
