"""A cell's link to its site's MQTT broker (paho-mqtt): requests in, events and status out.

The link never holds the cell up. Requests arrive on paho's network thread, are checked
there (a malformed one is answered with a ``request_rejected`` event and a warning) and
wait in an inbox that the run drains between two ticks. Events and status messages go to
an ordered outbox; one sender thread publishes them one at a time with QoS 1, the next
only when the broker has acknowledged the last. With the broker down the outbox grows,
the cell works on, and the outbox drains in order when paho has reconnected. The session
is persistent (``clean_session=False``, client id ``depal-cell-<cell>``): requests
published while the cell was away are delivered when it is back.
"""

from __future__ import annotations

import json
import logging
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from depal.site.messages import (
    EVENT_KINDS,
    CellStatus,
    MessageError,
    RequestMessage,
    cell_id,
    parse_request,
    topic,
)

__all__ = ["BrokerAddress", "BrokerError", "BrokerLink", "parse_broker", "send_request"]

log = logging.getLogger("depal.site")

QOS = 1


class BrokerError(Exception):
    """The broker cannot be used as asked (an address that is none, no connection)."""


@dataclass(frozen=True, slots=True)
class BrokerAddress:
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.host}:{self.port}"


def parse_broker(text: str) -> BrokerAddress:
    """``HOST:PORT`` (or ``HOST``, port 1883) as an address, else :class:`BrokerError`."""
    host, colon, port_text = text.rpartition(":")
    if not colon:
        host, port_text = text, "1883"
    host = host.strip("[]")
    if not host or any(c.isspace() for c in host):
        raise BrokerError(f"broker {text!r}: expected HOST:PORT, e.g. localhost:1883")
    try:
        port = int(port_text)
    except ValueError:
        raise BrokerError(f"broker {text!r}: port {port_text!r} is not a number") from None
    if not 1 <= port <= 65535:
        raise BrokerError(f"broker {text!r}: port {port} must be in 1–65535")
    return BrokerAddress(host, port)


@dataclass(slots=True)
class _Outgoing:
    topic: str
    payload: bytes
    retain: bool


class BrokerLink:
    """One cell on one broker; thread-safe. :meth:`start`, then :meth:`event`,
    :meth:`status` and :meth:`take_requests` as the run goes, :meth:`close` at the end.

    ``clock`` gives the run's simulated time for the events' ``time_s``.
    """

    def __init__(
        self,
        address: BrokerAddress,
        cell: str,
        *,
        clock: Callable[[], float] = lambda: 0.0,
        warn: Callable[[str], Any] = log.warning,
        keepalive: int = 5,
    ) -> None:
        import paho.mqtt.client as mqtt

        self.address = address
        self.cell = cell_id(cell)
        self.clock = clock
        self.warn = warn
        self.run_id = uuid.uuid4().hex[:12]
        self.keepalive = keepalive
        self._seq = 0
        self._cond = threading.Condition()
        self._outbox: deque[_Outgoing] = deque()
        self._inbox: deque[RequestMessage] = deque()
        self.on_request: Callable[[], object] | None = None
        """Called (on paho's network thread) when a well-formed request has arrived: the
        run's request thread takes it at once instead of at its next look."""
        self._connected = False
        self._ever_connected = threading.Event()
        self._acked: set[int] = set()
        self._closing = False
        self.sent = 0
        """Messages the broker has acknowledged."""
        self._client = client = mqtt.Client(
            mqtt.CallbackAPIVersion.VERSION2, client_id=f"depal-cell-{self.cell}",
            clean_session=False, protocol=mqtt.MQTTv311)
        client.will_set(topic(self.cell, "status"),
                        CellStatus(cell=self.cell, state="offline").model_dump_json(),
                        qos=QOS, retain=True)
        client.reconnect_delay_set(min_delay=1, max_delay=2)
        client.on_connect = self._on_connect
        client.on_disconnect = self._on_disconnect
        client.on_message = self._on_message
        client.on_subscribe = self._on_subscribe
        client.on_publish = self._on_publish
        self._sender = threading.Thread(target=self._send_loop, name=f"depal-{cell}-send",
                                        daemon=True)

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self, wait: float = 5.0) -> bool:
        """Connect in the background; True when connected (and subscribed) within ``wait``
        seconds. False: the cell works on and the link keeps trying."""
        try:
            self._client.connect_async(self.address.host, self.address.port,
                                       keepalive=self.keepalive)
        except (OSError, ValueError) as exc:
            raise BrokerError(f"broker {self.address}: {exc}") from None
        self._client.loop_start()
        self._sender.start()
        return self._ever_connected.wait(wait)

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def pending(self) -> int:
        """Messages not yet acknowledged by the broker."""
        with self._cond:
            return len(self._outbox)

    def flush(self, timeout: float) -> int:
        """Wait up to ``timeout`` s for the outbox to drain; the messages left."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._outbox and (left := deadline - time.monotonic()) > 0:
                self._cond.wait(min(left, 0.1))
            return len(self._outbox)

    def close(self, timeout: float = 10.0) -> int:
        """Deliver what is queued (up to ``timeout`` s), then disconnect cleanly (no last
        will); returns the messages that could not be delivered."""
        left = self.flush(timeout)
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        if self._sender.is_alive():
            self._sender.join(2.0)
        self._client.disconnect()
        self._client.loop_stop()
        return left

    # -- out ---------------------------------------------------------------------------------

    def event(self, kind: str, **fields: Any) -> None:
        """Queue an event of ``kind`` (one of :data:`EVENT_KINDS`) with ``fields``."""
        if kind not in EVENT_KINDS:
            raise ValueError(f"event kind must be one of {', '.join(EVENT_KINDS)}")
        with self._cond:
            self._seq += 1
            body = {"cell": self.cell, "run": self.run_id, "seq": self._seq, "kind": kind,
                    "time_s": round(float(self.clock()), 3), "wall": round(time.time(), 4)}
            body.update({k: v for k, v in fields.items() if v is not None})
            self._queue(_Outgoing(topic(self.cell, "events"), _dumps(body), retain=False))

    def status(self, state: str, **fields: Any) -> None:
        """Queue the cell's retained status."""
        message = CellStatus(cell=self.cell, state=state, run=self.run_id,  # type: ignore[arg-type]
                             time_s=round(float(self.clock()), 3),
                             wall=round(time.time(), 4), **fields)
        with self._cond:
            self._queue(_Outgoing(topic(self.cell, "status"),
                                  message.model_dump_json(exclude_none=True).encode(),
                                  retain=True))

    def _queue(self, message: _Outgoing) -> None:
        self._outbox.append(message)
        self._cond.notify_all()

    def _send_loop(self) -> None:
        """Publish the outbox's head, wait for its PUBACK, drop it; in order, one at a
        time, so that a broken connection loses nothing and reorders nothing (a message
        whose acknowledgement was lost is published again: consumers drop a repeated
        ``seq``)."""
        while True:
            with self._cond:
                while not self._closing and (not self._outbox or not self._connected):
                    self._cond.wait(0.5)
                if self._closing:
                    return
                head = self._outbox[0]
            try:
                self._send(head)
            except Exception:  # never lose the sender: the head stays, tried again
                log.exception("broker %s: publishing failed; trying again", self.address)
                time.sleep(0.5)

    def _send(self, head: _Outgoing) -> None:
        info = self._client.publish(head.topic, head.payload, qos=QOS, retain=head.retain)
        if info.rc != 0:  # not connected (any more): wait for the next connection
            with self._cond:
                self._connected = False if not self._client.is_connected() else self._connected
                self._cond.wait(0.2)
            return
        with self._cond:
            while (not self._closing and self._connected and info.mid not in self._acked
                   and not _published(info)):
                self._cond.wait(0.5)
            if info.mid in self._acked or _published(info):
                self._acked.discard(info.mid)
                if self._outbox and self._outbox[0] is head:
                    self._outbox.popleft()
                    self.sent += 1
                self._cond.notify_all()

    # -- in ----------------------------------------------------------------------------------

    def take_requests(self) -> list[RequestMessage]:
        """The well-formed requests received since the last call, in arrival order."""
        with self._cond:
            taken = list(self._inbox)
            self._inbox.clear()
        return taken

    def reject(self, why: str, request: RequestMessage | None = None,
               payload: bytes | None = None) -> None:
        """A request the cell will not make: a warning here, a ``request_rejected`` event
        on the broker."""
        shown = (request.model_dump_json(by_alias=True, exclude_none=True)
                 if request is not None else _excerpt(payload or b""))
        self.warn(f"broker {self.address}: request {shown} rejected: {why}")
        self.event("request_rejected", detail=why, request=shown,
                   box=request.box if request is not None else None,
                   **({"from": request.from_} if request is not None and request.from_ else {}))

    # -- paho's callbacks (its network thread) -----------------------------------------------

    def _on_connect(self, client: Any, userdata: Any, flags: Any, reason: Any,
                    properties: Any) -> None:
        if reason.is_failure:
            self.warn(f"broker {self.address}: connection refused ({reason})")
            return
        client.subscribe(topic(self.cell, "requests"), qos=QOS)

    def _on_subscribe(self, client: Any, userdata: Any, mid: int, reasons: Any,
                      properties: Any) -> None:
        if any(r.is_failure for r in reasons):
            self.warn(f"broker {self.address}: subscription to "
                      f"{topic(self.cell, 'requests')} refused ({reasons[0]})")
            return
        with self._cond:  # from here on the broker routes the cell's requests to it
            self._connected = True
            self._cond.notify_all()
        self._ever_connected.set()

    def _on_disconnect(self, client: Any, userdata: Any, flags: Any, reason: Any,
                       properties: Any) -> None:
        with self._cond:
            self._connected = False
            self._cond.notify_all()

    def _on_publish(self, client: Any, userdata: Any, mid: int, reason: Any,
                    properties: Any) -> None:
        with self._cond:
            self._acked.add(mid)
            self._cond.notify_all()

    def _on_message(self, client: Any, userdata: Any, message: Any) -> None:
        try:
            request = parse_request(message.payload)
        except MessageError as exc:
            self.reject(str(exc), payload=message.payload)
            return
        with self._cond:
            self._inbox.append(request)
        if (arrived := self.on_request) is not None:
            arrived()


def _published(info: Any) -> bool:
    """Whether paho has the broker's acknowledgement (False when the publish failed)."""
    try:
        return bool(info.is_published())
    except (RuntimeError, ValueError):
        return False


def _dumps(body: dict[str, Any]) -> bytes:
    return json.dumps(body, separators=(",", ":"), ensure_ascii=False).encode()


def _excerpt(payload: bytes, limit: int = 80) -> str:
    text = payload.decode("utf-8", errors="replace")
    return repr(text if len(text) <= limit else text[:limit] + "…")


def send_request(address: BrokerAddress, cell: str, request: RequestMessage,
                 timeout: float = 5.0) -> str:
    """Publish ``request`` to ``cell`` and wait for the broker's acknowledgement (QoS 1);
    returns the topic. :class:`BrokerError` when the broker cannot be reached in time."""
    import paho.mqtt.client as mqtt

    where = topic(cell, "requests")
    client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2,
                         client_id=f"depal-request-{uuid.uuid4().hex[:12]}",
                         protocol=mqtt.MQTTv311)
    client.connect_timeout = timeout
    try:
        client.connect(address.host, address.port, keepalive=max(5, int(timeout)))
    except (OSError, ValueError) as exc:
        why = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise BrokerError(f"broker {address}: cannot connect ({why}); the request was not "
                          "sent") from None
    client.loop_start()
    try:
        info = client.publish(where, request.model_dump_json(by_alias=True, exclude_none=True),
                              qos=QOS)
        try:
            info.wait_for_publish(timeout)
        except (RuntimeError, ValueError) as exc:
            raise BrokerError(f"broker {address}: {exc}; the request may not have been "
                              "sent") from None
        if not info.is_published():
            raise BrokerError(f"broker {address}: no acknowledgement within {timeout:g} s; "
                              "the request may not have been sent")
    finally:
        client.disconnect()
        client.loop_stop()
    return where
