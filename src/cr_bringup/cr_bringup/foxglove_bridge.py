"""The live view's server: ROS 2 topics as channels of a Foxglove WebSocket server (ROS-free).

:class:`FoxgloveServer` runs the server of the official Foxglove SDK (``foxglove-sdk``) and
offers each topic it is given as a channel with the topic's ``ros2msg`` schema -- the text the
bag writer puts in a bag (:func:`cr_bag.schema.message_definition`) -- and message encoding
``cdr``: the Foxglove app decodes the CDR bytes of a ROS 2 message natively, so the bridge
forwards them as they are, without decoding.

The server keeps what it sends to each client in a queue of its own, bounded to ``backlog``
messages: when a client does not read fast enough (or no longer reads), its oldest messages
are dropped, and :meth:`FoxgloveServer.forward` never waits. The SDK says so in its log
("outbox for client ADDRESS full", at most once every 30 s in a process); the server counts
these reports (``outbox_full``) and names the clients (``dropping_clients``). The SDK does
not tell how many messages it dropped. Nor does such a client hold up the server's stop: it
waits for the connections to close :data:`STOP_TIMEOUT` s at most.

Clients subscribe to channels on their own; ``on_interest`` is called (from the server's
thread) whenever the set of :meth:`FoxgloveServer.subscribed_topics` changes, so that its
owner subscribes in ROS only to what some client watches.
"""
from __future__ import annotations

import logging
import re
import threading
from typing import Callable, Optional

from cr_bag.schema import MESSAGE_ENCODING, SCHEMA_ENCODING
import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener

#: The port Foxglove connects to by default.
DEFAULT_PORT = 8765
#: Messages queued per client before its oldest are dropped.
DEFAULT_BACKLOG = 256
#: Seconds :meth:`FoxgloveServer.stop` waits for the connections to close. The SDK's own stop
#: waits for every client's close handshake: about 48 s for a client that no longer reads.
STOP_TIMEOUT = 2.0
#: The SDK's report of a client whose queue was full (its oldest messages were dropped).
_OUTBOX_FULL = re.compile(r'outbox for client (\S+) full')


class FoxgloveError(RuntimeError):
    """The server cannot start (e.g. its port is taken); the message is one line."""


class _Listener(ServerListener):
    """The SDK's callbacks (on its own threads), handed to the server."""

    def __init__(self, server: 'FoxgloveServer'):
        self.server = server

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.server._subscription(client.id, channel.topic, True)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.server._subscription(client.id, channel.topic, False)


class _SdkLog(logging.Handler):
    """The SDK's log records: counted when they report a full client queue, then passed on."""

    def __init__(self, server: 'FoxgloveServer', log: Callable[[int, str], None]):
        super().__init__(logging.INFO)
        self.server = server
        self.log = log

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        full = _OUTBOX_FULL.search(text)
        if full:
            self.server._outbox_full(full.group(1))
        self.log(record.levelno, text)


class FoxgloveServer:
    """A Foxglove WebSocket server on ``host:port`` (port 0: any free port, see :attr:`port`).

    ``log(level, text)`` receives the SDK's log (Python logging levels); ``on_interest()`` is
    called when the set of subscribed topics changes. Thread-safe.
    """

    def __init__(self, host: str = '127.0.0.1', port: int = DEFAULT_PORT,
                 backlog: int = DEFAULT_BACKLOG, name: str = 'Cyber Rodent mating task',
                 on_interest: Callable[[], None] = lambda: None,
                 log: Callable[[int, str], None] = lambda level, text: None):
        self._lock = threading.Lock()
        self._on_interest = on_interest
        self._channels: dict[str, foxglove.Channel] = {}
        self._subscribers: dict[str, set[int]] = {}     # topic -> ids of subscribed clients
        self._dropping: set[str] = set()                # addresses the SDK reported
        self.forwarded = 0
        self.outbox_full = 0
        sdk_log = logging.getLogger('foxglove')
        sdk_log.setLevel(logging.INFO)       # before the server starts: the SDK caches levels
        sdk_log.propagate = False
        self._handler = _SdkLog(self, log)
        sdk_log.addHandler(self._handler)
        self.context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context,
                server_listener=_Listener(self), message_backlog_size=backlog)
        except Exception as err:  # noqa: BLE001 -- the SDK raises its own error types
            sdk_log.removeHandler(self._handler)
            raise FoxgloveError(f'cannot serve on {host}:{port}: {err}') from None
        self.host = host

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return self._server.port

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    def add_channel(self, topic: str, type_name: str, definition: str) -> None:
        """Offer ``topic`` (type ``pkg/msg/Type``, ``ros2msg`` schema text) to every client."""
        channel = foxglove.Channel(
            topic, schema=foxglove.Schema(name=type_name, encoding=SCHEMA_ENCODING,
                                          data=definition.encode()),
            message_encoding=MESSAGE_ENCODING, context=self.context)
        with self._lock:
            self._channels[topic] = channel

    def forward(self, topic: str, data: bytes, log_time: Optional[int] = None) -> None:
        """Send one message's CDR bytes to the clients subscribed to ``topic``; never waits."""
        self._channels[topic].log(data, log_time=log_time)
        self.forwarded += 1

    def subscribed_topics(self) -> set[str]:
        """The topics at least one client subscribes to."""
        with self._lock:
            return {t for t, clients in self._subscribers.items() if clients}

    def stats(self) -> dict:
        """What the server has done so far, for diagnostics."""
        with self._lock:
            return {'port': self.port, 'channels': len(self._channels),
                    'clients': len(set().union(*self._subscribers.values())),
                    'subscriptions': sum(len(c) for c in self._subscribers.values()),
                    'forwarded': self.forwarded, 'outbox_full': self.outbox_full,
                    'dropping_clients': ' '.join(sorted(self._dropping))}

    def stop(self, timeout: float = STOP_TIMEOUT) -> bool:
        """Close every connection and the port, waiting at most ``timeout`` s; False when a
        client had not let its connection close by then (it is left to the process's exit).
        """
        stopper = threading.Thread(target=self._server.stop, name='foxglove-stop', daemon=True)
        stopper.start()
        stopper.join(timeout)
        logging.getLogger('foxglove').removeHandler(self._handler)
        return not stopper.is_alive()

    def _subscription(self, client: int, topic: str, subscribed: bool) -> None:
        with self._lock:
            clients = self._subscribers.setdefault(topic, set())
            before = bool(clients)
            (clients.add if subscribed else clients.discard)(client)
            changed = before != bool(clients)
        if changed:
            self._on_interest()

    def _outbox_full(self, address: str) -> None:
        with self._lock:
            self.outbox_full += 1
            self._dropping.add(address)
