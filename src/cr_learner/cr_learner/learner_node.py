"""learner: visual state and mating results -> one decision per 200 ms control step.

Wraps :class:`cr_learner.agent.Agent` (a bank of one learner of ``cr_learner.sarsa``: all of
the learning, and the books of each trial, are there). Topics, relative to the robot's
namespace:

* ``vision/state`` (cr_interfaces/VisualState) in: each state is one control step; the
  decision is published on ``learner/decision`` (cr_interfaces/Decision) with the state's
  stamp. A state with the stamp of the last one is a retransmission: the same decision is
  published again, nothing is learned twice; an older one is ignored.
* ``mating_result`` (cr_interfaces/MatingResult) in, from this robot's IR link: a success is
  the +1 of the mating (``Agent.mated()``), learned after the decision of the step of the
  attempt, whichever arrives first, and once per trial.
* ``/trial_event`` (cr_interfaces/TrialEvent) in, from the simulator: the END of trial n is
  the experimenter saying the trial is over. An END of a mated trial whose mating this learner
  has not learned yet (its IR link's result is still on its way, or was lost) is the mating:
  the +1 is learned then, at the same point of the learner's steps (the simulator ends a trial
  only after both robots' commands of its last step). The node then publishes the trial's
  books on ``learner/trial`` (cr_interfaces/TrialBooks, latched) and begins trial n + 1; the
  simulator waits for both robots' books before it places them again, and sends the END
  again while one is missing: an END repeated for the trial just finished is answered with
  its books again, an END of an earlier trial this learner has left without books of it (it
  was ahead) with empty ones, so the simulator never waits for a learner that is ahead.
  While it waits for its next trial (no state of it yet), the learner also publishes its
  latest books again every ``books_repeat`` s of wall time, so that a lost message of the
  books (the first ones too, before trial 0) costs time, not the run.

The computational delay: ``compute_delay`` (s, realtime) publishes each decision that much
later, on the wall's steady clock at the graph clock's pace (``real_time_factor``);
``delay_steps`` (lockstep) publishes at step k the action and attempt chosen at step
k - delay_steps (stop before the first), as the batch engine's trial procedure does.

Bad input is rejected before it reaches the agent and counted on ``/diagnostics`` as
``rejected_<why>`` (:mod:`cr_common.validate`); the weights never see it: a NaN or
out-of-range value in a state or an unknown feature (``state``), a state from another robot's
camera (``frame``), a malformed stamp (``stamp``), a state stamped more than
``future_tolerance`` ahead of the node's clock (``future``: it never becomes the reference
that makes later states stale; a trial event or a mating result may be one control step
more ahead, an END being stamped with the step after the last), a trial event of an unknown
kind or for a trial more than one ahead of this learner's (``event``).

A state older than the newest one taken is stale and dropped; but ``STALE_PATIENCE`` stale
states in a row while the newest is still ahead of the node's clock mean that the newest came
from no camera (a state of the future let through by a forged /clock): it is dropped
(``references_dropped``) and the state taken, so that no message can freeze the learner, and
with it the lockstep graph, which sends its step (and its /clock) again and again.

The learner state is checkpointed every ``checkpoint_every`` steps (0:
never within a trial) and at the end of every trial to ``checkpoint`` (when set), and
``resume:=true`` continues from that file. The checkpoint of a trial's end is the learner at
the start of the next trial, with the books of the ended one; it is written before those books
are published, so a learner started again from it publishes them again (the simulator and the
launcher may not have them yet) and is exactly where it was when its trial began.

A learner started again from the checkpoint of trial n's start that gets the END of trial n
before any state or START of it did not run the trial (it died after the simulator ended it,
before its own END): its books would not be the trial's. It answers with its latest books (next
trial n) stamped as that END, which the simulator takes as "place trial n again"
(``trials_lost``). The other learner, already past that END, gets a START of trial n stamped
later than it: it goes back to its state at trial n's start (kept one trial), and the trial runs
again as it would have.

A START of the trial in progress stamped later than a state the learner already took in it
means the simulator placed the robots again for the same trial (a node of the graph died and
was started again): the learner goes back to its state at the trial's start -- weights,
traces, visits, draws and books -- and ignores what is older than that START, so the trial runs
again as it would have (``replaced`` on /diagnostics). Every START of the trial in progress is
answered with the latest books stamped as the START: the simulator runs a trial placed again
only once both learners have answered (cr_sim.sim_node), so no state of the new run can reach
a learner before it has gone back (the first START of a trial, which the trial's first states
may overtake, never sends a learner back: those states are not older than it).

    ros2 run cr_learner learner --ros-args -r __ns:=/cr1 -p role:=sender -p seed:=1
"""
from __future__ import annotations

from collections import deque
import os
import sys
from typing import Optional

from cr_common.node import (float_param, GraphNode, int_param, LATCHED_HISTORY, ns_stamp, param,
                            ParameterError, run, stamp_ns, STEP_QUEUE)
from cr_common.observation import Feature, VisualState
from cr_common.robots import REAL_TIME_FACTORS, ROLES, STEP_SECONDS
from cr_common.validate import (EVENT_REASONS, RESULT_REASONS, STATE_REASONS,
                                validate_frame, validate_stamp, validate_trial_event,
                                validate_visual_state)
from cr_interfaces.msg import Decision as DecisionMsg
from cr_interfaces.msg import MatingResult, TrialBooks, TrialEvent
from cr_interfaces.msg import VisualState as VisualStateMsg
from cr_learner import checkpoint
from cr_learner.agent import Agent, warm_up
from cr_learner.config import LearnerConfig, LOSS_REWARD_MODES, POLICIES, SEARCHES
from rclpy.clock import Clock, ClockType

#: Stale states in a row after which the newest stamp taken is not believed (module doc).
STALE_PATIENCE = 5

#: LearnerConfig fields exposed as parameters: (name, description).
_CONFIG_PARAMS = (
    ('alpha', 'learning rate of eq (3)'), ('gamma', 'discount factor of eqs (4), (5), (8)'),
    ('lam', 'trace decay of eq (5)'), ('c_beta', 'speed of the increase of beta, eq (7)'),
    ('beta_max', 'upper bound of beta, eq (7)'),
    ('k_beta', 'intervals per state dimension for the visit counts of eq (7)'),
    ('beta_grid', 'visit counts of eq (7) per state type or shared'),
    ('rbf_sigma', 'width of the RBFs of eq (2)'),
    ('option_timeout', 'maximum primitive steps of an option'),
    ('use_macros', 'the three options are selectable'),
    ('loss_reward', 'reward of a loss of vision'),
    ('loss_reward_mode', f'the loss reward once, or per search step ({LOSS_REWARD_MODES})'),
    ('loss_terminal', 'a loss of vision ends the episode'),
    ('trace_reset_on_loss', 'a loss of vision resets the eligibility traces'),
    ('search', f'the hand-coded search ({SEARCHES})'),
    ('policy', f'how the robot acts ({POLICIES})'),
    ('freeze_after', "trials learned before a 'frozen' policy freezes"),
)


class LearnerNode(GraphNode):

    def __init__(self, **kwargs):
        super().__init__('learner', **kwargs)
        role = param(self, 'role', 'sender', "the robot's role in the mating", ROLES)
        seed = int_param(self, 'seed', 0, 0, 2**62, "the study's seed (draw addresses)")
        experiment = int_param(self, 'experiment', 0, 0, 2**32 - 1,
                               'the experiment of the study (draw addresses)')
        defaults = LearnerConfig()
        values = {}
        for name, text in _CONFIG_PARAMS:
            default = getattr(defaults, name)
            self.declare_parameter(name, default, _descriptor(text))
            values[name] = self.get_parameter(name).value
        try:
            config = LearnerConfig.from_dict({**defaults.to_dict(), **values, 'role': role})
        except ValueError as err:
            name = str(err).split()[0]        # LearnerConfig names the field first
            raise ParameterError(f"parameter '{name}': {err}") from None
        self.checkpoint_path = param(self, 'checkpoint', '', "checkpoint file ('' = none)")
        self.checkpoint_every = int_param(self, 'checkpoint_every', 500, 0, 10**9,
                                          'control steps between checkpoints within a trial '
                                          '(0 = only at the end of each trial)')
        resume = param(self, 'resume', False, 'continue from the checkpoint file when it exists')
        self.compute_delay = float_param(self, 'compute_delay', 0.0, 0.0, 10.0,
                                         's between a state and its decision (Table II: 0.24)')
        self.real_time_factor = float_param(
            self, 'real_time_factor', 1.0, *REAL_TIME_FACTORS,
            "realtime: the graph's clock's pace (sim s per wall s): the computational delay "
            "runs on the wall's steady clock, compute_delay / real_time_factor")
        self.delay_steps = int_param(self, 'delay_steps', 0, 0, 10,
                                     'lockstep: control steps between a decision and its '
                                     'command (the computational delay in whole steps)')
        books_repeat = float_param(self, 'books_repeat', 1.0, 0.01, 60.0,
                                   's of wall time between repeats of the latest books while '
                                   'the learner waits for its next trial')
        self.camera_frame = self.declare_camera_frame('states')
        self.future_tolerance = self.declare_future_tolerance(
            'a state (lockstep: less than one step)')

        last_books = None
        resumed = False
        if resume and self.checkpoint_path and os.path.exists(self.checkpoint_path):
            resumed = True
            try:
                self.agent = checkpoint.load(self.checkpoint_path)
                last_books = checkpoint.load_extra(self.checkpoint_path).get('books')
            except checkpoint.CheckpointError as err:
                raise ParameterError(f'checkpoint {self.checkpoint_path!r}: {err}') from None
            if self.agent.config != config or (self.agent.seed, self.agent.experiment) != (
                    seed, experiment):
                raise ParameterError(f'checkpoint {self.checkpoint_path} was made with another '
                                     'configuration, seed or experiment than the parameters give')
            self.get_logger().info(f'resumed from {self.checkpoint_path} at step '
                                   f'{self.agent.n_steps}')
        else:
            self.agent = Agent(config, seed, experiment)
            self.agent.begin_trial()          # trial 0
        warm_up(config)          # its first decisions on time (cr_learner.agent.warm_up)

        self.counters = {'steps': 0, 'matings': 0, 'retransmitted': 0, 'stale': 0,
                         'references_dropped': 0, 'books_repeated': 0, 'replaced': 0,
                         'trials_lost': 0}
        self.counters.update({f'rejected_{why}': 0 for why in
                              (*STATE_REASONS, *EVENT_REASONS, *RESULT_REASONS)})
        self.trial = self.agent.n_trials - 1   # the trial this agent is in
        self.mated = False          # learned from a mating since its trial began
        self.pending_mating = None  # the attempt stamp of a success not yet learned from
        self.last_stamp = -1
        self.trial_began_after = -1   # the last stamp of the previous trial
        self.last_decision = None
        self.delayed = deque()        # lockstep delay: decisions chosen, not yet executed
        self.at_trial_start = self.agent.get_state()   # to begin the trial again from
        self.first_stamp = None       # of the first state taken in the trial in progress
        self.last_books = last_books  # the books of the last ended trial (in checkpoints)
        self.events_seen = 0          # trial events taken since this process started
        #: resumed from a checkpoint and nothing of its trial seen since (module doc)
        self.may_have_lost = resumed
        #: the trial before, to go back to (module doc): its number, the state at its start,
        #: the books before it, and its END's stamp
        self.previous: Optional[dict] = None
        self.stale_run = 0            # stale states in a row

        self.decision_pub = self.create_publisher(DecisionMsg, 'learner/decision', STEP_QUEUE)
        self.trial_pub = self.create_publisher(TrialBooks, 'learner/trial', LATCHED_HISTORY)
        self.create_subscription(VisualStateMsg, 'vision/state', self.on_state, STEP_QUEUE)
        self.create_subscription(MatingResult, 'mating_result', self.on_mating_result, STEP_QUEUE)
        self.create_subscription(TrialEvent, '/trial_event', self.on_trial_event, 100)
        if last_books is not None and last_books.get('next_trial') == self.trial:
            self.books_msg = books_message(last_books)     # the ended trial's books, again
        else:
            self.books_msg = TrialBooks(trial=-1, next_trial=self.trial)
        self.waiting = True           # for the first state of self.trial
        self.trial_pub.publish(self.books_msg)
        self.create_timer(books_repeat, self.repeat_books,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def refused(self, msg, expected_frame=None, ahead: float = 0.0) -> bool:
        """Count and drop an input whose frame or stamp is not credible (module doc)."""
        why = None if expected_frame is None else validate_frame(msg.header, expected_frame)
        why = why or validate_stamp(msg.header.stamp, self.clock_ns(),
                                    self.future_tolerance + ahead)
        if why is not None:
            self.reject(why, f'{type(msg).__name__} of frame {msg.header.frame_id!r} stamped '
                             f'{stamp_ns(msg.header.stamp)} ns')
        return why is not None

    # -- control step ----------------------------------------------------------------------
    def on_state(self, msg: VisualStateMsg) -> None:
        why = validate_visual_state(msg)
        if why is not None:
            self.reject(why, f'feature {msg.feature}, angle {msg.angle}, size {msg.size}, '
                             f'bearing {msg.bearing}, area {msg.area}')
            return
        if self.refused(msg, self.camera_frame):
            return
        t = stamp_ns(msg.header.stamp)
        if t == self.last_stamp and self.last_decision is not None:
            self.counters['retransmitted'] += 1
            self.decision_pub.publish(self.last_decision)
            return
        if t < self.last_stamp:
            self.stale_run += 1
            now = self.clock_ns()
            if self.stale_run < STALE_PATIENCE or now is None or self.last_stamp <= now:
                self.counters['stale'] += 1
                return
            self.drop_reference(t)
        self.stale_run = 0
        try:
            decision = self.agent.step(VisualState(Feature(msg.feature), msg.angle, msg.size,
                                                   msg.bearing, msg.area))
        except ValueError as err:
            self.reject('state', str(err))
            return
        self.counters['steps'] += 1
        self.may_have_lost = False
        self.last_stamp = t
        if self.first_stamp is None:
            self.first_stamp = t
        self.waiting = False
        self.last_decision = DecisionMsg(
            header=msg.header, trial=max(0, self.trial), step=self.agent.n_steps - 1,
            action=decision.action, option=decision.option, searching=decision.searching,
            learning=decision.learning, attempt=decision.attempt,
            beta=float(decision.beta), q_values=list(decision.q_values),
            td_error=decision.td_error, reward=decision.reward)
        if self.delay_steps:
            # the command of this step is the decision of delay_steps steps ago (stop before)
            self.delayed.append((decision.action, decision.attempt))
            action, attempt = (self.delayed.popleft() if len(self.delayed) > self.delay_steps
                               else (0, False))
            self.last_decision.action, self.last_decision.attempt = action, attempt
        if self.compute_delay > 0.0:
            # the paper's robot took 240 ms from a state to its action: wall time, as on the
            # robot (the graph's clock comes in clock_step steps, and a little late: a delay on
            # it fired up to a step early or late)
            self.create_oneshot(self.compute_delay / self.real_time_factor,
                                lambda msg=self.last_decision: self.decision_pub.publish(msg),
                                clock=self.wall)
        else:
            self.decision_pub.publish(self.last_decision)
        if self.pending_mating is not None and self.pending_mating <= t:
            self.learn_mating()
        if self.checkpoint_path and self.checkpoint_every and \
                self.agent.n_steps % self.checkpoint_every == 0:
            self.save_checkpoint()

    def drop_reference(self, t: int) -> None:
        """The newest stamp taken was no camera's (module doc): the state stamped ``t`` is
        the reference from now on; the trial's beginning is not later than it.
        """
        self.counters['references_dropped'] += 1
        self.get_logger().warn(f'{self.stale_run} stale states in a row: the reference '
                               f'{self.last_stamp} ns came from no camera; {t} ns taken',
                               throttle_duration_sec=5.0)
        self.last_stamp = t - 1
        self.last_decision = None
        self.trial_began_after = min(self.trial_began_after, t - 1)
        if self.first_stamp is not None and self.first_stamp > t:
            self.first_stamp = t      # the first state of the trial that a camera made

    # -- trials ----------------------------------------------------------------------------
    def on_mating_result(self, msg: MatingResult) -> None:
        """A success is the +1 of the mating: learned once per trial, after the decision of
        the step of the attempt (the receiver's IR link may answer before that decision).
        """
        if self.refused(msg, ahead=STEP_SECONDS):
            return
        stamp = stamp_ns(msg.header.stamp)
        if not msg.success or self.mated or self.pending_mating is not None \
                or stamp <= self.trial_began_after:
            return            # a failure, a repeat, or the mating of a finished trial
        self.pending_mating = stamp
        if self.pending_mating <= self.last_stamp:
            self.learn_mating()

    def learn_mating(self) -> None:
        self.pending_mating = None
        self.agent.mated()
        self.mated = True
        self.counters['matings'] += 1

    def on_trial_event(self, msg: TrialEvent) -> None:
        """The simulator's trial numbering is the one that counts: a learner that missed
        trials (it was restarted from an older checkpoint) catches up, by one trial at most
        once it has seen an event (module doc).
        """
        why = validate_trial_event(msg, self.trial, catching_up=self.events_seen == 0)
        if why is not None:
            self.reject(why, f'trial event kind {msg.kind} of trial {msg.trial} in trial '
                             f'{self.trial}')
            return
        if self.refused(msg, ahead=STEP_SECONDS):
            return
        self.events_seen += 1
        start = stamp_ns(msg.header.stamp)
        if msg.trial < self.trial:
            if msg.kind == TrialEvent.END:    # sent again: this learner has left that trial
                self.answer_end(msg.trial)
            elif self.previous is not None and msg.trial == self.previous['trial'] \
                    and self.first_stamp is None and start > self.previous['end']:
                self.go_back(start)           # the other learner lost it (module doc)
                self.books_msg.header.stamp = msg.header.stamp
                self.trial_pub.publish(self.books_msg)
            return
        if msg.kind == TrialEvent.START:
            self.may_have_lost = False
            if msg.trial > self.trial:
                self.agent.begin_trial()
                self.trial = msg.trial
                self.trial_began_after = self.last_stamp
                self.at_trial_start = self.agent.get_state()
                self.first_stamp = None
            elif self.first_stamp is not None and self.first_stamp < start:
                self.begin_trial_again(start)
            self.books_msg.header.stamp = msg.header.stamp    # the answer (module doc)
            self.trial_pub.publish(self.books_msg)
            return
        if self.may_have_lost and msg.trial == self.trial and self.first_stamp is None:
            self.answer_lost(msg)
            return
        self.trial = msg.trial
        if not msg.truncated and not self.mated:
            self.learn_mating()
        self.finish_trial(msg.trial, start)

    def answer_lost(self, end: TrialEvent) -> None:
        """The END of a trial this learner did not run (module doc): its latest books,
        stamped as that END, ask the simulator to place the trial again.
        """
        self.counters['trials_lost'] += 1
        self.get_logger().warn(f'trial {end.trial} ended while this learner was down: asking '
                               'for it again', throttle_duration_sec=5.0)
        self.books_msg.header.stamp = end.header.stamp
        self.trial_pub.publish(self.books_msg)

    def go_back(self, start: int) -> None:
        """Back to the start of the trial before (module doc), placed again at ``start``;
        checkpointed there.
        """
        previous, self.previous = self.previous, None
        self.trial = previous['trial']
        self.at_trial_start = previous['state']
        self.books_msg, self.last_books = previous['books_msg'], previous['last_books']
        self.begin_trial_again(start)
        if self.checkpoint_path:
            self.save_checkpoint()

    def begin_trial_again(self, start: int) -> None:
        """The trial in progress placed again at sim time ``start`` (module doc): back to the
        state at its START; states and matings older than ``start`` are the stopped run's.
        """
        self.agent.set_state(self.at_trial_start)
        self.counters['replaced'] += 1
        self.mated = False
        self.pending_mating = None
        self.trial_began_after = self.last_stamp = start - 1
        self.first_stamp = None
        self.last_decision = None
        self.delayed.clear()
        self.waiting = True
        self.get_logger().warn(f'trial {self.trial} begins again from its start')

    def finish_trial(self, trial: int, end: int) -> None:
        """Checkpoint, then publish the books of ``trial`` (its END stamped ``end``); begin
        the next one.
        """
        self.previous = {'trial': trial, 'state': self.at_trial_start, 'end': end,
                         'books_msg': self.books_msg, 'last_books': self.last_books}
        books = self.agent.books()
        self.pending_mating = None
        fields = {'trial': trial, 'next_trial': trial + 1, 'mated': self.mated,
                  'reward': books['reward'], 'losses': books['losses'],
                  'learning_steps': books['learning_steps'],
                  'search_steps': books['search_steps'], 'attempts': books['attempts'],
                  'face': [int(v) for v in books['face'].ravel()],
                  'stamp_ns': self.get_clock().now().nanoseconds}
        self.mated = False
        self.agent.begin_trial()
        self.trial = trial + 1
        self.trial_began_after = self.last_stamp
        self.delayed.clear()
        self.at_trial_start = self.agent.get_state()
        self.first_stamp = None
        self.last_books = fields
        self.books_msg = books_message(fields)
        self.waiting = True
        if self.checkpoint_path:
            self.save_checkpoint()
        self.trial_pub.publish(self.books_msg)

    def answer_end(self, trial: int) -> None:
        """An END sent again for a trial this learner has left: its books of that trial
        again (they were lost), or empty ones when it left that trial without books of it (it
        was ahead).
        """
        self.counters['books_repeated'] += 1
        if self.books_msg.trial == trial:
            self.trial_pub.publish(self.books_msg)
            return
        msg = TrialBooks(trial=trial, next_trial=trial + 1)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.trial_pub.publish(msg)

    def repeat_books(self) -> None:
        """Wall-clock liveness only: the latest books again while the next trial has not
        begun for this learner (they may have been lost on the way).
        """
        if self.waiting:
            self.counters['books_repeated'] += 1
            self.trial_pub.publish(self.books_msg)

    # -- housekeeping ----------------------------------------------------------------------
    def save_checkpoint(self) -> None:
        """The agent now, with the books of the last ended trial (:func:`books_message`)."""
        checkpoint.save(self.agent, self.checkpoint_path,
                        extra={'books': self.last_books} if self.last_books else None)

    def on_shutdown(self) -> None:
        # with checkpoint_every 0 the checkpoint stays the start of the trial in progress:
        # started again, the learner begins that trial again with the simulator
        if self.checkpoint_path and self.checkpoint_every:
            self.save_checkpoint()
        super().on_shutdown()


def books_message(fields: dict) -> TrialBooks:
    """The TrialBooks message of a trial's books as :meth:`LearnerNode.finish_trial` keeps
    them (in the checkpoint too).
    """
    msg = TrialBooks(**{k: v for k, v in fields.items() if k != 'stamp_ns'})
    msg.header.stamp = ns_stamp(int(fields['stamp_ns']))
    return msg


def _descriptor(text):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(description=text + ' (validated by LearnerConfig)')


def main(args=None):
    return run(LearnerNode, args)


if __name__ == '__main__':
    sys.exit(main())
