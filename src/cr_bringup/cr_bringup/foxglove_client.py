"""A small client of the Foxglove WebSocket protocol, speaking it as the Foxglove app does: the
probe with which the live view's tests and benchmark watch ``foxglove_bridge`` (ROS-free).

:class:`FoxgloveClient` connects (subprotocol ``foxglove.sdk.v1``), keeps the channels the
server advertises, subscribes to channels by topic and returns the messages it receives
(:class:`Message`: topic, log time, CDR bytes); :func:`decoder` decodes a channel's messages
from its advertised ``ros2msg`` schema (mcap_ros2), as Foxglove does.

    python -m cr_bringup.foxglove_client ws://127.0.0.1:8765 [--topics T ...] [--seconds S]

subscribes to the given topics (default: every channel, also those advertised later), reads
every message until the server closes the connection (or for S seconds) and prints how many
messages and bytes it received per topic.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
import re
import struct
import sys
import time
from typing import Callable, Collection, Iterable, Optional

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

#: The subprotocol of the Foxglove WebSocket protocol the SDK's server speaks.
SUBPROTOCOL = 'foxglove.sdk.v1'
#: Opcode of a binary Message Data frame: uint32 subscription id, uint64 log time, payload.
MESSAGE_DATA = 0x01
_MESSAGE_HEADER = struct.Struct('<BIQ')
#: The server's status when it refuses a subscription.
_UNKNOWN_CHANNEL = re.compile(r'Unknown channel ID: (\d+)')


@dataclass(frozen=True)
class Message:
    """One message as the server sent it."""

    topic: str
    log_time: int      #: ns
    data: bytes        #: the message in the channel's encoding (CDR)


class FoxgloveClient:
    """One connection to a Foxglove WebSocket server.

    ``max_queue``: frames the connection buffers before it stops reading the socket (a client
    that does not call :meth:`receive` then leaves the server's queue for it to fill up).
    """

    def __init__(self, url: str, timeout: float = 10.0, max_queue: int = 16):
        self.ws = connect(url, subprotocols=[SUBPROTOCOL], compression=None, max_size=None,
                          max_queue=max_queue, open_timeout=timeout, legacy=True)
        self.server_info = json.loads(self.ws.recv(timeout=timeout))
        if self.server_info.get('op') != 'serverInfo':
            raise ConnectionError(f'{url}: expected serverInfo first, got {self.server_info}')
        self.channels: dict[int, dict] = {}           # id -> advertisement
        self.status: list[dict] = []                  # the server's status messages
        self.subscriptions: dict[int, dict] = {}      # subscription id -> channel
        self.resubscribed = 0                         # subscriptions asked for again
        self._last_subscription = 0
        self.closed = False

    def topics(self) -> dict[str, dict]:
        """The advertised channels by topic."""
        return {c['topic']: c for c in self.channels.values()}

    def receive(self, timeout: Optional[float] = None) -> Optional[Message]:
        """The next message (advertisements and status on the way are taken in); None when
        none came within ``timeout`` s, or once the connection is closed (:attr:`closed`).
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            frame = self._frame(left)
            if frame is None or isinstance(frame, Message):
                return frame

    def _frame(self, timeout: Optional[float]):
        """The next frame: a Message, True for any other frame, None on timeout or close."""
        try:
            frame = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return None
        except ConnectionClosed:
            self.closed = True
            return None
        if isinstance(frame, str):
            self._on_text(json.loads(frame))
            return True
        if frame[0] == MESSAGE_DATA:
            _, subscription, log_time = _MESSAGE_HEADER.unpack_from(frame)
            channel = self.subscriptions.get(subscription)
            if channel is not None:
                return Message(channel['topic'], log_time, frame[_MESSAGE_HEADER.size:])
        return True

    def _on_text(self, msg: dict) -> None:
        op = msg.get('op')
        if op == 'advertise':
            self.channels.update({c['id']: c for c in msg['channels']})
        elif op == 'unadvertise':
            for channel_id in msg['channelIds']:
                self.channels.pop(channel_id, None)
        elif op == 'status':
            self.status.append(msg)
            unknown = _UNKNOWN_CHANNEL.fullmatch(msg.get('message', ''))
            if unknown:
                self._subscribe_again(int(unknown.group(1)))

    def _subscribe_again(self, channel_id: int) -> None:
        """The server refused a subscription to a channel it had just advertised: the SDK
        sends the advertisement before it knows the channel itself. Ask again (once the
        channel is advertised, the server knows it by now); drop it if it is not.
        """
        for subscription, channel in list(self.subscriptions.items()):
            if channel['id'] != channel_id:
                continue
            if channel_id in self.channels:
                self.resubscribed += 1
                self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                    {'id': subscription, 'channelId': channel_id}]}))
            else:
                del self.subscriptions[subscription]

    def wait_for_topics(self, topics: Iterable[str], timeout: float) -> None:
        """Read until every one of ``topics`` is advertised; TimeoutError naming the missing."""
        wanted = set(topics)
        deadline = time.monotonic() + timeout
        while not wanted <= self.topics().keys():
            left = deadline - time.monotonic()
            if left <= 0 or self.closed:
                raise TimeoutError(f'not advertised: {sorted(wanted - self.topics().keys())}')
            self._frame(min(left, 0.5))

    def subscribe(self, topics: Iterable[str]) -> None:
        """Subscribe to the channels of ``topics`` (advertised ones; once each)."""
        by_topic = self.topics()
        watched = {c['id'] for c in self.subscriptions.values()}
        new = []
        for topic in topics:
            channel = by_topic[topic]
            if channel['id'] not in watched:
                self._last_subscription += 1
                subscription = self._last_subscription
                self.subscriptions[subscription] = channel
                watched.add(channel['id'])
                new.append({'id': subscription, 'channelId': channel['id']})
        if new:
            self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))

    def watch(self, on_message: Callable[[Message], None],
              topics: Optional[Collection[str]] = None,
              until: Callable[[], bool] = lambda: False) -> None:
        """Subscribe to ``topics`` (default: every channel, also those advertised later) and
        hand each message to ``on_message``, until the connection closes or ``until()``.
        """
        advertised = -1
        while not self.closed and not until():
            if len(self.channels) != advertised:       # new channels: watch them too
                advertised = len(self.channels)
                self.subscribe(t for t in self.topics() if topics is None or t in topics)
            frame = self._frame(0.5)
            if isinstance(frame, Message):
                on_message(frame)

    def close(self, timeout: Optional[float] = None) -> None:
        """Close the connection, waiting ``timeout`` s at most for the server's answer
        (default: the websockets package's, 10 s).
        """
        if timeout is not None:
            self.ws.close_timeout = timeout
        self.ws.close()

    def __enter__(self) -> 'FoxgloveClient':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def decoder(channel: dict) -> Callable[[bytes], object]:
    """Decodes the CDR messages of an advertised ``ros2msg`` channel (mcap_ros2, as Foxglove
    decodes them: from the advertised schema text alone).
    """
    if channel['encoding'] != 'cdr' or channel['schemaEncoding'] != 'ros2msg':
        raise ValueError(f'{channel["topic"]}: not a ros2msg/cdr channel: {channel}')
    schema = Schema(id=channel['id'], name=channel['schemaName'], encoding='ros2msg',
                    data=channel['schema'].encode())
    return DecoderFactory().decoder_for('cdr', schema)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='foxglove_client', description=__doc__.split('\n\n')[0])
    p.add_argument('url', help='e.g. ws://127.0.0.1:8765')
    p.add_argument('--topics', nargs='+', default=None, help='topics to watch (default: all)')
    p.add_argument('--seconds', type=float, default=0.0, help='s to read (0: until closed)')
    args = p.parse_args(argv)
    counts: dict[str, list[int]] = {}

    def count(msg: Message) -> None:
        n = counts.setdefault(msg.topic, [0, 0])
        n[0] += 1
        n[1] += len(msg.data)
    end = time.monotonic() + args.seconds if args.seconds else float('inf')
    with FoxgloveClient(args.url) as client:
        client.watch(count, args.topics, until=lambda: time.monotonic() > end)
    for topic, (n, size) in sorted(counts.items()):
        print(f'{topic}: {n} messages, {size} bytes')
    return 0


if __name__ == '__main__':
    sys.exit(main())
