"""A cell's link to a real Mosquitto: own requests only, persistent sessions, buffering."""

from __future__ import annotations

import pytest

from depal.site.link import BrokerError, BrokerLink, parse_broker
from depal.site.messages import MessageError, parse_request, topic


def test_parse_broker_addresses() -> None:
    assert str(parse_broker("localhost:1884")) == "localhost:1884"
    assert parse_broker("broker.site").port == 1883
    for bad, why in (("host:port", "not a number"), (":1883", "HOST:PORT"),
                     ("h:70000", "1–65535")):
        with pytest.raises(BrokerError, match=why):
            parse_broker(bad)


@pytest.mark.parametrize(("payload", "why"), [
    (b"not json", "not JSON"),
    (b"\xff\xfe", "not UTF-8"),
    (b"[1, 2]", "a JSON object is expected, not list"),
    (b'{"box": "b1"}', "priority is missing"),
    (b'{"box": "b1", "priority": "high"}', "priority must be a number"),
    (b'{"box": "b1", "priority": 1.5}', r"priority 1\.5 must be in \[0, 1\]"),
    (b'{"box": "b1", "priority": NaN}', r"must be in \[0, 1\]"),
    (b'{"box": "b1", "barcode": "80012345", "priority": 0.2}', "exactly one of"),
    (b'{"priority": 0.2}', "exactly one of"),
    (b'{"barcode": "80x", "priority": 0.2}', "8 to 14 digits"),
    (b'{"box": "b1", "priority": 0.2, "urgent": true}', "unknown field 'urgent'"),
])
def test_malformed_requests_say_why(payload: bytes, why: str) -> None:
    with pytest.raises(MessageError, match=why):
        parse_request(payload)


def test_a_good_request_parses() -> None:
    r = parse_request(b'{"barcode": "8001234567804", "priority": 0.2, "from": "staff"}')
    assert (r.asked, r.priority, r.from_) == ("8001234567804", 0.2, "staff")
    assert topic("c1", "requests") == "depal/c1/requests"
    with pytest.raises(MessageError, match="cell id"):
        topic("c/1", "events")


def _link(broker, cell: str) -> BrokerLink:
    link = BrokerLink(parse_broker(broker.address), cell, warn=lambda text: None)
    assert link.start(5.0), "the link did not connect"
    return link


def test_two_cells_on_one_broker_each_get_only_their_own_requests(broker, listener) -> None:
    a, b = _link(broker, "cellA"), _link(broker, "cellB")
    try:
        listener.publish("depal/cellA/requests", {"box": "b1", "priority": 0.5})
        listener.publish("depal/cellB/requests", {"box": "b7", "priority": 0.9})
        listener.publish("depal/cellA/requests", {"box": "b2", "priority": 0.1})
        got: dict[str, list] = {"a": [], "b": []}
        assert listener.wait_for(lambda: (got["a"].extend(a.take_requests()),
                                          got["b"].extend(b.take_requests()),
                                          len(got["a"]) == 2 and len(got["b"]) == 1)[-1], 5)
        assert [r.box for r in got["a"]] == ["b1", "b2"]
        assert [(r.box, r.priority) for r in got["b"]] == [("b7", 0.9)]
    finally:
        a.close(2), b.close(2)


def test_a_malformed_request_is_answered_on_the_events_topic(broker, listener) -> None:
    warned: list[str] = []
    link = BrokerLink(parse_broker(broker.address), "c1", warn=warned.append)
    assert link.start(5)
    try:
        listener.publish("depal/c1/requests", b'{"box": "b1", "priority": 7}')
        assert listener.wait_for(lambda: listener.events("c1", "request_rejected"), 5)
        event = listener.events("c1", "request_rejected")[0]
        assert "priority 7 must be in [0, 1]" in event["detail"]
        assert warned and "rejected" in warned[0]
        assert link.take_requests() == []
    finally:
        link.close(2)


def test_a_request_sent_while_the_cell_is_away_arrives_when_it_is_back(broker, listener) -> None:
    link = _link(broker, "c1")  # the broker now keeps c1's session
    link.close(2)
    listener.publish("depal/c1/requests", {"box": "b3", "priority": 0.4, "id": "m1"})
    again = _link(broker, "c1")
    try:
        got: list = []
        assert listener.wait_for(lambda: bool(got.extend(again.take_requests()) or got), 5)
        assert [(r.box, r.id) for r in got] == [("b3", "m1")]
    finally:
        again.close(2)


def test_events_made_while_the_broker_is_down_are_published_in_order(broker, listener) -> None:
    link = _link(broker, "c1")
    try:
        link.event("started")
        assert listener.wait_for(lambda: len(listener.events("c1")) == 1, 5)
        broker.stop()
        for k in range(20):
            link.event("stored", box=f"b{k}")
        link.status("running", stored=20)
        assert link.pending >= 20  # kept, not lost
        broker.start()
        assert link.flush(15) == 0
        assert link.sent >= 22  # 21 events and the status, acknowledged (some maybe twice)
        assert listener.wait_for(lambda: len(listener.events("c1")) == 21, 15)
        events = listener.events("c1")
        assert [e["seq"] for e in events] == list(range(1, 22))
        assert [e.get("box") for e in events[1:]] == [f"b{k}" for k in range(20)]
    finally:
        link.close(2)


def test_a_cell_that_dies_is_marked_offline_by_its_last_will(broker, listener) -> None:
    link = _link(broker, "c9")
    link.status("running")
    assert link.flush(5) == 0
    link._client._sock.close()  # the process dies: no DISCONNECT reaches the broker
    link._client.loop_stop()

    def offline() -> bool:
        states = [b.get("state") for t, b in listener.messages if t == "depal/c9/status"]
        return bool(states) and states[-1] == "offline"

    assert listener.wait_for(offline, 20)
    # the status is retained: whoever looks later sees it
    from tests.depal.conftest import Listener

    later = Listener(broker.address, client_id="later")
    try:
        assert later.wait_for(lambda: any(t == "depal/c9/status" and
                                          b.get("state") == "offline"
                                          for t, b in later.messages), 5)
    finally:
        later.close()


def test_the_schemas_in_the_docs_are_the_models() -> None:
    import json
    from pathlib import Path

    from depal.site.messages import json_schemas

    folder = Path(__file__).resolve().parents[2] / "docs" / "schemas"
    for name, schema in json_schemas().items():
        on_file = json.loads((folder / f"{name}.schema.json").read_text(encoding="utf-8"))
        assert on_file == schema, f"docs/schemas/{name}.schema.json is out of date"


def test_a_request_is_made_once_per_ref_and_keeps_its_source() -> None:
    from depal.logistics import LogisticsDB
    from depal.run import builtin_pallet

    with LogisticsDB() as db:
        db.load_catalogue()
        db.import_manifest(builtin_pallet(0, 4))
        assert db.request("b1", 0.5, source="broker", ref="m1") == "b1"
        assert db.request("b1", 0.9, source="broker", ref="m1") == "b1"  # delivered again
        db.request("b2", 0.2, source="cli")
        assert db.requested_as("m1") == "b1" and db.requested_as("m2") is None
        log = db.request_log()
        assert [(r["box"], r["priority"], r["source"], r["ref"]) for r in log] == [
            ("b1", 0.5, "broker", "m1"), ("b2", 0.2, "cli", None)]
        with pytest.raises(ValueError, match="source must be one of"):
            db.request("b3", 0.2, source="mqtt")
