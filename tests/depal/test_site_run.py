"""depal run on a real Mosquitto: requests in, events out, a broker restart, three cells."""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import pytest

from depal.run import DepalletizingRun, RunConfig


def _run(broker, cell: str = "c1") -> DepalletizingRun:
    return DepalletizingRun(RunConfig(broker=broker.address, cell=cell), warn=lambda text: None)


@pytest.mark.slow
def test_requests_from_the_broker_are_made_met_and_reported(broker, listener) -> None:
    with _run(broker) as job:
        first = job.pallet.boxes[-1].id
        listener.publish("depal/c1/requests", {"box": first, "priority": 1.0, "from": "staff",
                                               "id": "m-1"})
        listener.publish("depal/c1/requests", {"box": first, "priority": 1.0, "id": "m-1"})
        listener.publish("depal/c1/requests", {"box": "b99", "priority": 0.5})
        listener.publish("depal/c1/requests", b"{oops")
        summary = job.run()
    assert summary.ok
    data = summary.to_json()
    # the duplicate delivery (same id) made no second request
    assert [(r["box"], r["source"]) for r in data["requests"]] == [(first, "broker")]
    assert data["requests"][0]["met_s"] is not None
    assert listener.wait_for(lambda: listener.events("c1", "ended"), 10)
    events = listener.events("c1")
    kinds = [e["kind"] for e in events]
    # a malformed payload is answered as it arrives, before the run starts if need be
    assert kinds.index("started") < kinds.index("stored") and kinds[-1] == "ended"
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
    stored = [e["box"] for e in events if e["kind"] == "stored"]
    assert stored == [r.id for r in summary.per_box]
    accepted = listener.events("c1", "request_accepted")
    assert [(e["box"], e.get("from")) for e in accepted] == [(first, "staff")]
    met = listener.events("c1", "request_met")
    assert [(e["box"], e["source"]) for e in met] == [(first, "broker")]
    rejected = [e["detail"] for e in listener.events("c1", "request_rejected")]
    assert any("b99: not on the pallet" in why for why in rejected)
    assert any("not JSON" in why for why in rejected)
    def status() -> list[dict]:
        return [b for t, b in listener.messages if t == "depal/c1/status"]

    # the last status is retained and may arrive after the last event on a busy machine
    assert listener.wait_for(lambda: status() and status()[-1]["state"] == "idle", 10)
    assert status()[-1]["stored"] == summary.stored


@pytest.mark.slow
def test_a_broker_restart_in_the_middle_of_a_run_loses_nothing(broker, listener) -> None:
    restarts: list[str] = []
    held: list[int] = []

    def on_stored(rec, job) -> None:
        if len(job.backend.stored) == 2:
            broker.stop()
            restarts.append(f"stopped after {rec.id}")
        elif len(job.backend.stored) == 5:
            held.append(job.site.link.pending)  # made while the broker was down
            broker.start()
            restarts.append(f"started after {rec.id}")

    with DepalletizingRun(RunConfig(broker=broker.address, cell="c1"), on_stored=on_stored,
                          warn=lambda text: None) as job:
        summary = job.run()
    assert summary.ok and len(restarts) == 2
    assert held[0] >= 6  # three stores: an event and a status each
    assert listener.wait_for(lambda: listener.events("c1", "ended"), 20)
    events = listener.events("c1")
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1)), "a gap: lost events"
    assert [e["box"] for e in events if e["kind"] == "stored"] == [r.id for r in summary.per_box]
    assert events[-1]["kind"] == "ended" and events[-1]["stored"] == summary.stored


def _cell_run(address: str, cell: str, seed: int) -> dict:
    summary = DepalletizingRun(RunConfig(broker=address, cell=cell, seed=seed, boxes=4,
                                         broker_wait=10.0), warn=lambda text: None)
    with summary as job:
        return job.run().to_json()


@pytest.mark.slow
def test_three_cells_in_a_process_pool_on_one_broker(broker, listener) -> None:
    cells = ["cell1", "cell2", "cell3"]
    with ProcessPoolExecutor(max_workers=3) as pool:
        futures = {cell: pool.submit(_cell_run, broker.address, cell, k)
                   for k, cell in enumerate(cells)}
        asked: set[str] = set()
        while len(asked) < len(cells) and not all(f.done() for f in futures.values()):
            for cell in cells:
                if cell not in asked and listener.events(cell, "started"):
                    for k in range(1, 5):  # every case: the ones not stored yet are made
                        listener.publish(f"depal/{cell}/requests",
                                         {"box": f"b{k}", "priority": 0.5, "from": cell})
                    asked.add(cell)
            listener.wait_for(lambda: False, 0.05)
        results = {cell: f.result(timeout=300) for cell, f in futures.items()}
    assert asked == set(cells)
    for cell in cells:
        data = results[cell]
        assert data["stored"] == data["boxes"] == 4
        assert listener.wait_for(lambda c=cell: listener.events(c, "ended"), 20)
        accepted = listener.events(cell, "request_accepted")
        rejected = listener.events(cell, "request_rejected")
        assert len(accepted) + len(rejected) == 4, "each request answered once"
        assert accepted, "the cell made none of its requests"
        assert {e["from"] for e in accepted} == {cell}  # only its own
        assert all("already stored" in e["detail"] for e in rejected)
        made = [r for r in data["requests"] if r["source"] == "broker"]
        assert sorted(r["box"] for r in made) == sorted(e["box"] for e in accepted)
        assert all(r["met_s"] is not None for r in made)
    topics = listener.topics()
    assert {f"depal/{c}/{t}" for c in cells for t in ("events", "status")} <= topics


def test_depal_request_over_the_broker_reaches_the_cell(broker, listener) -> None:
    out = subprocess.run([sys.executable, "-m", "depal", "request", "8001234567804",
                          "--priority", "0.3", "--broker", broker.address, "--cell", "c4",
                          "--from", "desk"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "depal/c4/requests" in out.stdout
    assert listener.wait_for(lambda: any(t == "depal/c4/requests" for t, _ in listener.messages))
    body = next(b for t, b in listener.messages if t == "depal/c4/requests")
    assert body["barcode"] == "8001234567804" and body["from"] == "desk" and body["id"]
    bad = subprocess.run([sys.executable, "-m", "depal", "request", "b1", "--priority", "0.3",
                          "--broker", "127.0.0.1:1", "--cell", "c4"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1
    assert bad.stderr.strip() == ("depal request: broker 127.0.0.1:1: cannot connect "
                                  "(Connection refused); the request was not sent")
