"""The checks of every input (cr_common.validate): each bound, each enumeration, each window."""
import math
from types import SimpleNamespace as NS

from cr_common import validate as v
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

SEC = 1_000_000_000


def stamp(ns: int = 0, sec=None, nanosec=None):
    return NS(sec=ns // SEC if sec is None else sec, nanosec=ns % SEC if nanosec is None
              else nanosec)


def header(ns: int = 0, frame: str = 'cr1/camera'):
    return NS(stamp=stamp(ns), frame_id=frame)


def state(feature=2, angle=0.5, size=0.5, bearing=0.1, area=100.0):
    return NS(feature=feature, angle=angle, size=size, bearing=bearing, area=area)


def decision(**kw):
    d = {'action': 3, 'option': -1, 'searching': False, 'beta': 2.0, 'q_values': [0.1] * 12,
         'td_error': math.nan, 'reward': 0.0}
    d.update(kw)
    return NS(**d)


def test_stamps_from_the_future_beyond_the_tolerance_are_refused():
    now = 10 * SEC
    assert v.validate_stamp(stamp(now), now) is None
    assert v.validate_stamp(stamp(now + SEC), now, 1.0) is None
    assert v.validate_stamp(stamp(now + SEC + 1), now, 1.0) == 'future'
    assert v.validate_stamp(stamp(now + 10**6 * SEC), now) == 'future'   # the 1e6 s state
    assert v.validate_stamp(stamp(0), now) is None                      # old: the node decides
    assert v.validate_stamp(stamp(now + SEC // 5), now, 0.1) == 'future'   # one lockstep step


def test_a_node_without_a_clock_judges_no_stamp_as_future_only_malformed_ones():
    assert v.validate_stamp(stamp(10**6 * SEC), None) is None    # on sim time, no /clock yet
    assert v.validate_stamp(stamp(sec=-1), None) == 'stamp'


@pytest.mark.parametrize('sec, nanosec', [(-1, 0), (0, SEC), (0, 2**32 - 1)])
def test_malformed_stamps_are_refused(sec, nanosec):
    assert v.validate_stamp(stamp(sec=sec, nanosec=nanosec), 0) == 'stamp'


def test_a_malformed_clock_is_refused_any_time_is_not():
    assert v.validate_clock(NS(clock=stamp(sec=-1, nanosec=0))) == 'clock'
    assert v.validate_clock(NS(clock=stamp(sec=0, nanosec=SEC))) == 'clock'
    assert v.validate_clock(NS(clock=stamp(sec=2**31 - 1, nanosec=SEC - 1))) is None
    assert v.validate_clock(NS(clock=stamp(0))) is None


def test_a_frame_from_another_robot_is_refused():
    assert v.validate_frame(header(frame='cr1/camera'), 'cr1/camera') is None
    assert v.validate_frame(header(frame='cr2/camera'), 'cr1/camera') == 'frame'
    assert v.validate_frame(header(frame=''), 'cr1/camera') == 'frame'


@pytest.mark.parametrize('kw', [{'feature': 3}, {'feature': 255}, {'angle': math.nan},
                                {'angle': 1.5}, {'size': -0.1}, {'size': math.inf},
                                {'bearing': 4.0}, {'bearing': math.nan}, {'area': -1.0},
                                {'area': 1e308}, {'feature': 1, 'angle': math.nan}])
def test_bad_visual_states_are_refused(kw):
    assert v.validate_visual_state(state(**kw)) == 'state'


def test_good_visual_states_pass_and_nothing_seen_needs_no_numbers():
    assert v.validate_visual_state(state()) is None
    assert v.validate_visual_state(state(feature=1, angle=0.0, size=1.0, bearing=-math.pi,
                                         area=0.0)) is None
    nan = math.nan
    assert v.validate_visual_state(state(feature=0, angle=nan, size=nan, bearing=nan,
                                         area=nan)) is None


@pytest.mark.parametrize('kw, why', [
    ({'action': 9}, 'action'), ({'action': -1}, 'action'), ({'action': 255}, 'action'),
    ({'option': 5}, 'decision'), ({'option': 12}, 'decision'),
    ({'beta': math.nan}, 'decision'), ({'beta': -1.0}, 'decision'),
    ({'beta': 1e308}, 'decision'), ({'q_values': [math.nan] * 12}, 'decision'),
    ({'q_values': [1e308]}, 'decision'), ({'q_values': [0.0] * 13}, 'decision'),
    ({'td_error': math.inf}, 'decision'), ({'td_error': 1e308}, 'decision'),
    ({'reward': math.nan}, 'decision'), ({'reward': -1e308}, 'decision'),
    ({'searching': True, 'beta': math.inf}, 'decision'),
])
def test_bad_decisions_are_refused(kw, why):
    assert v.validate_decision(decision(**kw)) == why


def test_good_decisions_pass_with_nan_where_the_message_allows_it():
    assert v.validate_decision(decision()) is None
    assert v.validate_decision(decision(option=11, td_error=-0.3, reward=-1.0)) is None
    assert v.validate_decision(decision(q_values=[0.0] * 9)) is None      # without macros
    # while searching (vision lost) beta and the Q-values are NaN
    assert v.validate_decision(decision(searching=True, beta=math.nan,
                                        q_values=[math.nan] * 12)) is None


@pytest.mark.parametrize('right, left', [(1e9, 0.0), (0.0, -0.26), (math.nan, 0.0),
                                         (math.inf, math.inf), (1e308, -1e308)])
def test_wheel_commands_beyond_the_physical_bound_are_refused(right, left):
    assert v.validate_wheels(NS(right=right, left=left), 0.25) == 'command'


def test_wheel_commands_within_the_bound_pass():
    assert v.validate_wheels(NS(right=0.2, left=-0.25), 0.25) is None


def image(h=120, w=160, step=None, encoding='rgb8', data=None):
    step = 3 * w if step is None else step
    return NS(height=h, width=w, step=step, encoding=encoding,
              data=bytes(h * step) if data is None else data)


def twist(x=0.0, y=0.0, z=0.0, roll=0.0, pitch=0.0, yaw=0.0):
    return NS(twist=NS(linear=NS(x=x, y=y, z=z), angular=NS(x=roll, y=pitch, z=yaw)))


@pytest.mark.parametrize('kw', [{'x': math.nan}, {'yaw': math.inf}, {'x': 0.3}, {'yaw': 10.0},
                                {'x': 0.2, 'yaw': 1.0}, {'y': 0.1}, {'z': 0.1}, {'roll': 0.1},
                                {'pitch': -0.1}, {'x': 1e300}])
def test_velocity_commands_a_differential_drive_cannot_follow_are_refused(kw):
    assert v.validate_twist(twist(**kw), 0.25, 0.12) == 'command'


def test_velocity_commands_within_the_wheels_bound_pass():
    for kw in ({}, {'x': 0.25}, {'x': -0.15}, {'yaw': 0.25 / 0.06}, {'x': 0.15, 'yaw': 0.8}):
        assert v.validate_twist(twist(**kw), 0.25, 0.12) is None, kw


def camera_info(width=160, height=120, k=(50.9, 0.0, 79.5, 0.0, 114.6, 59.5, 0.0, 0.0, 1.0)):
    return NS(width=width, height=height, k=list(k))


@pytest.mark.parametrize('msg', [camera_info(width=320), camera_info(height=0, k=[0.0] * 9),
                                 camera_info(k=[math.nan] * 9), camera_info(k=[0.0] * 9),
                                 camera_info(k=[-1.0, 0, 0, 0, 1.0, 0, 0, 0, 1]),
                                 camera_info(k=[1.0] * 4)])
def test_camera_info_that_does_not_describe_the_images_is_refused(msg):
    assert v.validate_camera_info(msg, 160, 120) == 'camera_info'


def test_camera_info_of_the_images_passes():
    assert v.validate_camera_info(camera_info(), 160, 120) is None


@pytest.mark.parametrize('msg, why', [
    (image(encoding='bgr8'), 'encoding'), (image(encoding=''), 'encoding'),
    (image(h=0), 'shape'), (image(w=0), 'shape'), (image(step=100), 'shape'),
    (image(data=b'\0' * 10), 'shape'), (image(h=2048, w=2048), 'size'),
])
def test_bad_images_are_refused(msg, why):
    assert v.validate_image(msg, max_pixels=1 << 20) == why


def test_good_images_pass_padded_rows_too():
    assert v.validate_image(image(), 1 << 20) is None
    assert v.validate_image(image(step=3 * 160 + 4), 1 << 20) is None


def test_trial_events_move_on_by_one_trial_at_most():
    assert v.validate_trial_event(NS(kind=1, trial=5), 5) is None
    assert v.validate_trial_event(NS(kind=2, trial=6), 5) is None
    assert v.validate_trial_event(NS(kind=2, trial=0), 5) is None        # sent again: old
    assert v.validate_trial_event(NS(kind=2, trial=7), 5) == 'event'
    assert v.validate_trial_event(NS(kind=1, trial=2**32 - 1), 5) == 'event'
    assert v.validate_trial_event(NS(kind=3, trial=5), 5) == 'event'
    assert v.validate_trial_event(NS(kind=0, trial=5), 5) == 'event'
    # a learner started without a checkpoint takes the first event it sees, however far
    assert v.validate_trial_event(NS(kind=2, trial=70), 0, catching_up=True) is None


def books(trial, next_trial=None, reward=0.0):
    return NS(trial=trial, next_trial=trial + 1 if next_trial is None else next_trial,
              reward=reward)


def test_books_are_of_the_trial_in_progress_or_the_next():
    assert v.validate_books(books(-1), -1) is None           # before the first trial
    assert v.validate_books(books(4), 4) is None             # trial 4 ended
    assert v.validate_books(books(2), 4) is None             # old: kept or not by the node
    assert v.validate_books(books(5), 4) == 'books'          # ready for trial 6 in trial 4
    assert v.validate_books(books(2**31 - 2), 4) == 'books'
    assert v.validate_books(books(3, 7), 4) == 'books'
    assert v.validate_books(books(-2), 4) == 'books'
    assert v.validate_books(books(-1, 4), 4) is None         # started again: none ended yet
    assert v.validate_books(books(-1, 6), 4) == 'books'
    assert v.validate_books(books(4, reward=math.nan), 4) == 'books'


def status(**kw):
    d = {'input': 1, 'tx_sequences': [], 'tx_kinds': []}
    d.update(kw)
    return NS(**d)


@pytest.mark.parametrize('kw', [{'input': 0}, {'input': 4}, {'tx_sequences': [1]},
                                {'tx_sequences': [1, 2], 'tx_kinds': [1]},
                                {'tx_sequences': [1], 'tx_kinds': [9]},
                                {'tx_sequences': list(range(5)), 'tx_kinds': [1] * 5}])
def test_impossible_ir_statuses_are_refused(kw):
    assert v.validate_ir_status(status(**kw)) == 'status'


def test_possible_ir_statuses_pass():
    assert v.validate_ir_status(status()) is None
    assert v.validate_ir_status(status(input=2, tx_sequences=[7], tx_kinds=[2])) is None


def test_a_count_of_matings_rises_by_one_at_most_within_a_session():
    assert v.validate_matings(7, 3, 7, 3) is None
    assert v.validate_matings(7, 4, 7, 3) is None
    assert v.validate_matings(7, 5, 7, 3) == 'matings'
    assert v.validate_matings(7, 2, 7, 3) is None          # an older status, come late
    assert v.validate_matings(8, 0, 7, 3) is None          # a new session: a new count
    assert v.validate_matings(8, 2**32 - 1, 7, 3) is None   # ... which the node takes as is


floats = st.one_of(st.floats(), st.sampled_from([math.nan, math.inf, -math.inf, 1e308]))


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 255), floats, floats, floats, floats)
def test_an_accepted_state_has_only_bounded_numbers(feature, angle, size, bearing, area):
    """Whatever passes validate_visual_state is a state the learner's agent takes."""
    msg = state(feature, angle, size, bearing, area)
    if v.validate_visual_state(msg) is None:
        assert feature in (0, 1, 2)
        if feature != 0:
            assert 0.0 <= angle <= 1.0 and 0.0 <= size <= 1.0
            assert abs(bearing) <= math.pi and 0.0 <= area <= v.VALUE_LIMIT


@settings(max_examples=150, deadline=None)
@given(st.integers(-128, 255), st.integers(-128, 127), st.booleans(), floats,
       st.lists(floats, max_size=14), floats, floats)
def test_an_accepted_decision_has_only_bounded_numbers(action, option, searching, beta, q, td,
                                                       reward):
    msg = decision(action=action, option=option, searching=searching, beta=beta, q_values=q,
                   td_error=td, reward=reward)
    if v.validate_decision(msg) is None:
        assert 0 <= action <= 8 and option in (-1, 9, 10, 11) and len(q) <= 12
        for x in (beta, *q) if not searching else ():
            assert math.isfinite(x) and abs(x) <= v.VALUE_LIMIT
        assert math.isfinite(reward) and abs(reward) <= v.VALUE_LIMIT
        assert math.isnan(td) or abs(td) <= 2 * v.VALUE_LIMIT
