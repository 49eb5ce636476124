"""A minimal Foxglove websocket client for the tests, written from the protocol: the
``foxglove.sdk.v1`` subprotocol, JSON text frames (``serverInfo``, ``advertise``;
``subscribe`` from the client) and binary message-data frames (opcode 1, then the
subscription id as u32, the log time as u64, little-endian, then the message).

Messages are decoded with a rosbags typestore built from the ros2msg schemas the server
advertised, not from armlab's builders.
"""

from __future__ import annotations

import json
import struct
import time
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from websockets.sync.client import connect

from armlab_testutils import DEADLINE

SUBPROTOCOL = "foxglove.sdk.v1"
_MESSAGE_DATA = 1
_SEPARATOR = "=" * 80


def schema_types(name: str, text: str) -> dict[str, Any]:
    """The message types of a ros2msg schema: ``name``'s definition, then each
    dependency after a line of 80 ``=`` and ``MSG: pkg/Type``."""
    parts = text.split(_SEPARATOR)
    types = dict(get_types_from_msg(parts[0], name))
    for part in parts[1:]:
        header, _, body = part.strip("\n").partition("\n")
        assert header.startswith("MSG: "), header
        package, _, msg = header.removeprefix("MSG: ").partition("/")
        types.update(get_types_from_msg(body, f"{package}/msg/{msg}"))
    return types


class Client:
    """One connection: :attr:`server_info`, :attr:`channels` by topic (as advertised),
    :meth:`subscribe` and :meth:`message`."""

    def __init__(self, url: str):
        self.ws = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=DEADLINE,
                          proxy=None, max_size=None)
        self.subprotocol = self.ws.subprotocol
        self.server_info = self._json(DEADLINE)
        self.channels: dict[str, dict[str, Any]] = {}
        self._subscriptions: dict[int, str] = {}
        self._pending: list[tuple[str, int, bytes]] = []
        self.typestore = get_typestore(Stores.EMPTY)

    def close(self) -> None:
        self.ws.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _recv(self, deadline: float) -> str | bytes:
        left = deadline - time.monotonic()
        assert left > 0, "timed out waiting for the server"
        frame: str | bytes = self.ws.recv(timeout=left)
        return frame

    def _json(self, timeout: float) -> dict[str, Any]:
        frame = self._recv(time.monotonic() + timeout)
        assert isinstance(frame, str), frame
        message: dict[str, Any] = json.loads(frame)
        return message

    def _take(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] == "advertise":
                for channel in message["channels"]:
                    self.channels[channel["topic"]] = channel
                    if channel["schemaEncoding"] == "ros2msg":
                        self.typestore.register(schema_types(channel["schemaName"],
                                                             channel["schema"]))
            return
        opcode, sub, log_time = struct.unpack_from("<BIQ", frame)
        assert opcode == _MESSAGE_DATA, opcode
        self._pending.append((self._subscriptions[sub], log_time, frame[13:]))

    def wait_channels(self, *topics: str, timeout: float = DEADLINE) -> None:
        deadline = time.monotonic() + timeout
        while not set(topics) <= set(self.channels):
            self._take(self._recv(deadline))

    def subscribe(self, *topics: str) -> None:
        self.wait_channels(*topics)
        subs = []
        for topic in topics:
            sub = len(self._subscriptions) + 1
            self._subscriptions[sub] = topic
            subs.append({"id": sub, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def message(self, topic: str | None = None, timeout: float = DEADLINE
                ) -> tuple[str, int, Any]:
        """The next message (on ``topic``; those of other topics wait for their turn):
        topic, log time, decoded."""
        deadline = time.monotonic() + timeout
        while True:
            for k, (got, log_time, data) in enumerate(self._pending):
                if topic is None or got == topic:
                    del self._pending[k]
                    msgtype = self.channels[got]["schemaName"]
                    return got, log_time, self.typestore.deserialize_cdr(data, msgtype)
            self._take(self._recv(deadline))
