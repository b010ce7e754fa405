"""Helpers for depal's tests: boxes written as corners, the sample pallets' folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from depal.selection.cases import Box

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "pallets"


def box(box_id: str, lo: tuple[float, float, float], hi: tuple[float, float, float]) -> Box:
    """A box from its lower and upper corners, which is how the cases here are drawn."""
    size = tuple(b - a for a, b in zip(lo, hi, strict=True))
    center = tuple((a + b) / 2 for a, b in zip(lo, hi, strict=True))
    return Box(id=box_id, size=size, center=center)  # type: ignore[arg-type]


def settled_cell(boxes: list[Box], seed: int = 1):
    """A cell with ``boxes`` loaded, settled and snapshotted (the reference for collapses)."""
    from depal.cell import Cell

    cell = Cell(seed=seed)
    cell.load_pallet(boxes)
    cell.settle()
    cell.snapshot()
    return cell


def leaning_cell():
    """A 0.4 × 0.3 × 0.2 case lying on the pallet with one edge and on a 12 cm case with
    its bottom: tilted about 20° (what tests/depal/test_tilted.py takes, and the scene of
    docs/img/tilted_grasp.py)."""
    import math

    import numpy as np

    from depal.cell import Cell

    cell = Cell(seed=1)
    cell.load_pallet([box("low", (1.25, -0.25, 0.0), (1.45, 0.25, 0.12)),
                      box("lean", (0.9, -0.15, 0.0), (1.3, 0.15, 0.2))])
    floor = float(cell.box_pose("low")[0][2]) - 0.06
    t = math.radians(20.0)
    turn = np.array([[math.cos(t), 0.0, -math.sin(t)], [0.0, 1.0, 0.0],
                     [math.sin(t), 0.0, math.cos(t)]])
    centre = np.array([0.92, 0.0, floor]) + turn @ np.array([0.2, 0.0, 0.1])
    cell.bc.resetBasePositionAndOrientation(cell.boxes["lean"], centre.tolist(),
                                            [0.0, -math.sin(t / 2), 0.0, math.cos(t / 2)])
    cell.settle()
    cell.snapshot()
    return cell


def look(robot, **options) -> None:
    """What the robot's skills know of the cases: what the cell's cameras see now."""
    from depal.cell.perception import VisionSystem

    VisionSystem.for_cell(robot.cell, seed=robot.seed, **options).update(robot.cell,
                                                                         robot.knowledge)


@pytest.fixture
def examples() -> Path:
    return EXAMPLES


@pytest.fixture
def broker():
    """A real Mosquitto on a free loopback port (stopped afterwards). CI installs it; a
    machine without it skips these tests unless DEPAL_REQUIRE_MOSQUITTO is set."""
    import os

    from depal.site.local_broker import LocalBroker, find_mosquitto

    if find_mosquitto() is None:
        if os.environ.get("DEPAL_REQUIRE_MOSQUITTO"):
            pytest.fail("mosquitto is not installed (apt-get install mosquitto)")
        pytest.skip("mosquitto is not installed (apt-get install mosquitto)")
    with LocalBroker() as running:
        yield running


class Listener:
    """The site's management side in a test: a persistent MQTT session on ``depal/#``."""

    def __init__(self, address: str, client_id: str = "management") -> None:
        import threading

        import paho.mqtt.client as mqtt

        host, _, port = address.rpartition(":")
        self.messages: list[tuple[str, dict]] = []
        self._lock = threading.Lock()
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id,
                                  clean_session=False)
        self.client.reconnect_delay_set(1, 2)
        self.client.on_message = self._on_message
        self.client.on_connect = lambda c, *a: c.subscribe("depal/#", qos=1)
        self.client.connect(host, int(port))
        self.client.loop_start()

    def _on_message(self, client, userdata, message) -> None:
        import json

        try:
            body = json.loads(message.payload)
        except ValueError:
            body = {"raw": message.payload.decode(errors="replace")}
        with self._lock:
            self.messages.append((message.topic, body))

    def events(self, cell: str, kind: str | None = None) -> list[dict]:
        """The cell's events, each seq once (QoS 1 may deliver one twice), in seq order."""
        with self._lock:
            found = {b["seq"]: b for t, b in self.messages
                     if t == f"depal/{cell}/events" and (kind is None or b.get("kind") == kind)}
        return [found[s] for s in sorted(found)]

    def topics(self) -> set[str]:
        with self._lock:
            return {t for t, _ in self.messages}

    def publish(self, topic: str, payload) -> None:
        import json

        data = payload if isinstance(payload, bytes) else json.dumps(payload)
        self.client.publish(topic, data, qos=1).wait_for_publish(5)

    def wait_for(self, predicate, timeout: float = 20.0) -> bool:
        import time

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.02)
        return predicate()

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()


@pytest.fixture
def listener(broker):
    heard = Listener(broker.address)
    assert heard.wait_for(lambda: heard.client.is_connected(), 5)
    yield heard
    heard.close()
