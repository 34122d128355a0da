"""The two Cyber Rodents of the mating task: the constants every package shares, written once.

Robot index 0 is the sender (namespace ``/cr1``, IR id 1), index 1 the receiver (``/cr2``,
IR id 2) (paper section III: "one CR is predefined as sender ... one CR is predefined as
receiver").
"""
from __future__ import annotations

#: The roles, in robot-index order.
ROLES = ('sender', 'receiver')
#: Robot indices.
SENDER, RECEIVER = 0, 1
#: ROS namespaces of the robots, in robot-index order.
NAMESPACES = ('/cr1', '/cr2')
#: IR link ids (``cr_interfaces/msg/IrFrame`` from_id / to_id), in robot-index order.
IR_IDS = (1, 2)

#: The control period, s (Table II: "time step 200 ms").
STEP_SECONDS = 0.2
#: The range of the realtime mode's real-time factor: sim seconds per wall second of the
#: graph's clock.
REAL_TIME_FACTORS = (0.1, 50.0)
#: The control period in integer nanoseconds (stamps of the lockstep graph).
STEP_NS = 200_000_000

#: The number of basic actions (Table I).
N_PRIMITIVES = 9
#: The number of macro actions (section IV-B: rotate-to-target, move-back, move-forward).
N_OPTIONS = 3

#: The bound of each wheel's speed, m/s, and the range it may be set in: the default and range
#: of the validated configuration's ``world.max_wheel_speed`` (``cr_sim.config``), which the
#: world, the simulator and the wheels node take (Table I's fastest wheel is 0.2 m/s).
MAX_WHEEL_SPEED = 0.25
MAX_WHEEL_SPEED_RANGE = (0.2, 2.0)

#: The distance between the two wheels, m (ours: the paper does not give it), the default of
#: the configuration's ``world.wheel_base``: the kinematics of ``cr_common.diff_drive``.
WHEEL_BASE = 0.12

#: The size mapping constant A0 (pixels) of the simulated camera, s = exp(-A / A0): the
#: calibration of ``cr_sim.camera.calibrate_a0`` (a partner face at 0.9 m gives s = 0.6).
SIMULATION_A0 = 261.0


def role_of(robot: int) -> str:
    """'sender' or 'receiver' of a robot index; ValueError for anything else."""
    if robot not in (SENDER, RECEIVER):
        raise ValueError(f'robot index must be {SENDER} (sender) or {RECEIVER} (receiver), '
                         f'got {robot!r}')
    return ROLES[robot]
