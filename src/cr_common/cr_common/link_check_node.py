"""link_check: proves that two robot namespaces talk every cr_interfaces type over DDS.

Run one per namespace; each publishes a known sample of every message of cr_interfaces on
``link_check/<Type>`` (relative, so ``/cr1/link_check/Decision``...), serves
``link_check/reset_trial``, subscribes to the partner namespace's samples, checks each one
field by field and calls the partner's service. It exits 0 once it has received and verified
every type, had its service call answered and seen the partner report the same
(``link_check/verified``); 1 on a mismatch or when ``timeout`` runs out.

    ros2 run cr_common link_check --ros-args -r __ns:=/cr1 -p partner:=/cr2
"""
import sys
import time

from cr_common.node import float_param, int_param, LATCHED, param, run
from cr_interfaces import msg as crm
from cr_interfaces.srv import ResetTrial
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Bool, Header

#: Every message type of cr_interfaces.
MESSAGE_TYPES = (crm.Blob, crm.Blobs, crm.VisualState, crm.WheelVelocities, crm.Decision,
                 crm.IrFrame, crm.IrStatus, crm.MatingResult, crm.TrialEvent, crm.TrialBooks)


def sample_messages(robot_id: int) -> dict:
    """A sample of every cr_interfaces message, distinct per robot id, with every field set."""
    k = float(robot_id)
    blob = crm.Blob(kind=crm.Blob.FACE, bearing=-0.25 * k, area=100.0 + k,
                    centroid_x=40.0 + k, centroid_y=60.5)

    def header():
        return Header(frame_id=f'cr{robot_id}/camera')

    samples = {
        crm.Blob: blob,
        crm.Blobs: crm.Blobs(header=header(), blobs=[blob, crm.Blob(kind=crm.Blob.LED, bearing=0.1,
                                                                    area=12.0, centroid_x=1.0,
                                                                    centroid_y=2.0)]),
        crm.VisualState: crm.VisualState(header=header(), feature=crm.VisualState.FACE,
                                         angle=0.5 - 0.01 * k, size=0.42, bearing=-0.25 * k,
                                         area=100.0 + k),
        crm.WheelVelocities: crm.WheelVelocities(header=header(), right=0.075 * k,
                                                 left=-0.075 * k),
        crm.Decision: crm.Decision(header=header(), trial=3, step=17 + robot_id, action=5,
                                   option=crm.Decision.ROTATE_TO_TARGET, searching=False,
                                   learning=True, attempt=robot_id == 1, beta=1.05,
                                   q_values=[0.1 * i for i in range(12)], td_error=-0.5,
                                   reward=0.0),
        crm.IrFrame: crm.IrFrame(header=header(), from_id=robot_id, to_id=3 - robot_id,
                                 epoch=2**64 - robot_id, peer_epoch=2**32 + robot_id,
                                 sequence=7, kind=crm.IrFrame.REQUEST,
                                 payload=list(b'{"alpha": 0.125}'),
                                 mac=[(17 * i + robot_id) % 256 for i in range(32)]),
        crm.MatingResult: crm.MatingResult(header=header(), sequence=7, success=True,
                                           partner_id=3 - robot_id, partner_payload=list(b'{}'),
                                           reason=''),
        crm.IrStatus: crm.IrStatus(header=header(), epoch=2**63 + robot_id,
                                   frames_sent=3 * robot_id, frames_received=2 * robot_id,
                                   matings=robot_id, pending=True),
        crm.TrialEvent: crm.TrialEvent(header=header(), kind=crm.TrialEvent.END, trial=3,
                                       steps=40 + robot_id, truncated=False),
        crm.TrialBooks: crm.TrialBooks(header=header(), trial=3, next_trial=4, mated=True,
                                       reward=1.0 - k, losses=robot_id,
                                       learning_steps=20 + robot_id,
                                       search_steps=robot_id, attempts=2,
                                       face=[robot_id * i % 7 for i in range(25)]),
    }
    assert set(samples) == set(MESSAGE_TYPES)
    return samples


class LinkCheck(Node):
    """Publishes this robot's samples and verifies the partner's."""

    def __init__(self):
        super().__init__('link_check')
        self.robot_id = int_param(self, 'robot_id', 1, 1, 2,
                                  'id of this robot (1 = sender, 2 = receiver)')
        partner = param(self, 'partner', '/cr2', 'namespace of the partner robot').rstrip('/')
        timeout = float_param(self, 'timeout', 30.0, 0.1, 3600.0,
                              's of wall time before giving up')
        self.expected = sample_messages(3 - self.robot_id)
        self.verified = set()
        self.failures = []
        self.reset_answered = False
        self.done = False
        self.exit_code = 0

        self._sample_publishers = []
        for msg_type, sample in sample_messages(self.robot_id).items():
            pub = self.create_publisher(msg_type, f'link_check/{msg_type.__name__}', LATCHED)
            pub.publish(sample)
            self._sample_publishers.append(pub)
            self.create_subscription(msg_type, f'{partner}/link_check/{msg_type.__name__}',
                                     lambda m, t=msg_type: self._check(t, m), LATCHED)
        self._verified_pub = self.create_publisher(Bool, 'link_check/verified', LATCHED)
        self.partner_verified = False
        self._announced = False
        self.create_subscription(Bool, f'{partner}/link_check/verified',
                                 lambda m: setattr(self, 'partner_verified', m.data), LATCHED)
        self.create_service(ResetTrial, 'link_check/reset_trial', self._on_reset)
        self._client = self.create_client(ResetTrial, f'{partner}/link_check/reset_trial')
        self._call = None
        self.create_timer(0.05, self._poll)
        self._deadline = self.get_clock().now().nanoseconds + int(timeout * 1e9)

    def _check(self, msg_type, msg):
        if msg == self.expected[msg_type]:
            self.verified.add(msg_type)
        else:
            self.failures.append(
                f'{msg_type.__name__}: got {msg}, expected {self.expected[msg_type]}')

    def _on_reset(self, request, response):
        response.success = request.reason == f'link check from robot {3 - self.robot_id}'
        response.trial = self.robot_id
        response.message = 'ok' if response.success else f'unexpected reason {request.reason!r}'
        return response

    def _poll(self):
        if self._call is None and self._client.service_is_ready():
            self._call = self._client.call_async(
                ResetTrial.Request(reason=f'link check from robot {self.robot_id}'))
        if self._call is not None and self._call.done() and not self.reset_answered:
            result = self._call.result()
            if result.success and result.trial == 3 - self.robot_id:
                self.reset_answered = True
            else:
                self.failures.append(f'reset_trial answered {result}')
        complete = self.reset_answered and len(self.verified) == len(MESSAGE_TYPES)
        if complete and not self._announced:
            self._verified_pub.publish(Bool(data=True))
            self._announced = True
        if self.failures:
            self.finish()
        elif complete and self.partner_verified:
            self.finish()
        elif self.get_clock().now().nanoseconds > self._deadline:
            missing = sorted(t.__name__ for t in MESSAGE_TYPES if t not in self.verified)
            self.failures.append(f'timeout: missing {missing}, reset answered: '
                                 f'{self.reset_answered}, partner verified: '
                                 f'{self.partner_verified}')
            self.finish()

    def finish(self) -> None:
        """Report; before going, let every reader acknowledge our samples and announcement.

        A node that failed waits too: its partner judges our samples for itself (a node that
        found a mismatch and left at once left its partner only a timeout to report).
        """
        self.done = True
        publishers = (*self._sample_publishers, self._verified_pub)
        deadline = time.monotonic() + 5.0
        while (time.monotonic() < deadline
               and any(pub.get_subscription_count() == 0 for pub in publishers)):
            time.sleep(0.05)
        for pub in publishers:
            pub.wait_for_all_acked(Duration(seconds=5.0))
        if self.failures:
            for failure in self.failures:
                self.get_logger().error(failure)
            self.exit_code = 1
            return
        self.get_logger().info(
            f'verified {len(self.verified)} message types and the reset_trial service of the '
            'partner')


def main(args=None):
    return run(LinkCheck, args)


if __name__ == '__main__':
    sys.exit(main())
