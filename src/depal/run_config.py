"""What a run is asked to do: :class:`RunConfig`, and the built-in pallets ``depal run``
empties when given none (:func:`builtin_pallet`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from depal.cell.layout import CellLayout
from depal.errors import DataError
from depal.run_requests import ScheduledRequest
from depal.selection.generator import PalletSpec, generate_pallet
from depal.selection.pallet import Pallet

__all__ = ["DEFAULT_BOXES", "DEFAULT_SEED", "RUN_PALLET", "RunConfig", "builtin_pallet"]

DEFAULT_SEED = 0
DEFAULT_BOXES = 8
RUN_PALLET = PalletSpec(width_y=1.2, depth_x=0.6, height_z=0.6, front_x=1.0,
                        footprint=(0.25, 0.5))
"""The built-in pallets' load: 1.2 × 0.6 × 0.6 m from x = 1.0 m, cases 0.25–0.5 m across.

Within the KR60's reach everywhere, and every case fits a top compartment (0.76 × 0.74 m
inside a trolley) some way round. More cases than it holds come from taller, then
deeper and wider loads (up to case study 1's 1.6 × 0.8 × 1.0 m)."""


def builtin_pallet(seed: int = DEFAULT_SEED, boxes: int = DEFAULT_BOXES) -> Pallet:
    """A seeded mixed pallet of ``boxes`` cases (the same seed, the same pallet).

    :func:`~depal.selection.generator.generate_pallet` fills a load volume layer by layer;
    the first ``boxes`` cases it makes are the lowest ones, so keeping them keeps every case
    supported. Barcodes are the generator's (800 + 10 digits), which depal's catalogue
    maps to the top compartments.
    """
    if boxes < 1:
        raise DataError(f"boxes: {boxes} must be at least 1")
    volumes = (RUN_PALLET, replace(RUN_PALLET, height_z=1.0),
               replace(RUN_PALLET, width_y=1.6, depth_x=0.8, height_z=1.0))
    most = 0
    for spec in volumes:
        pallet = generate_pallet(seed, spec)
        if len(pallet.boxes) >= boxes:
            return Pallet(boxes=pallet.boxes[:boxes])
        most = max(most, len(pallet.boxes))
    raise DataError(f"boxes: seed {seed} makes at most {most} cases, not {boxes}")


@dataclass(slots=True)
class RunConfig:
    """What to run. The defaults are ``depal run`` with no arguments."""

    pallet: Pallet | None = None
    """The pallet; None: :func:`builtin_pallet` of ``seed`` and ``boxes``."""
    pallet_source: str | None = None
    """How to name the pallet in the database and the output (a file name)."""
    seed: int = DEFAULT_SEED
    boxes: int = DEFAULT_BOXES
    speed: float | None = None
    """Fraction of the KR60's joint speeds (the paper's cell ran at 0.04); None: 1.0, or
    what the resumed run used."""
    w: float = 0.5
    """Weight of the request priority l in Eq. 3."""
    strategy: str | None = None
    """How Algorithm 1 orders the cases (:class:`~depal.selection.strategies.Strategy`);
    None: ``h_plus_l``, or what the resumed run used."""
    fault_drop: float | None = None
    """Chance per transfer that the case drops in transit; None: 0, or the resumed run's."""
    db: str | Path | None = None
    """The logistics database file; None: an in-memory one."""
    resume: bool = False
    """Continue the pallet recorded in ``db`` (its manifest less the cases stored)."""
    gui: bool = False
    """PyBullet's window (needs a display), paced to real time."""
    read_chance: float = 1.0
    """Chance vision decodes a label it sees well enough (1: always; less models labels
    a scanner misreads)."""
    unreadable: frozenset[str] = frozenset()
    """Cases whose label vision never reads: they go to the barcode reader."""
    recognise_by_size: bool = True
    """Whether a lifted case whose label no camera read is recognised by its measured size
    and weight when only one product of the manifest still on the pallet has them (the
    reader is then not needed); False: only labels recognise a case."""
    requests: Sequence[ScheduledRequest] = ()
    max_stores: int | None = None
    """Stop after this many cases are stored (a kill between two cases)."""
    max_sim_s: float | None = None
    """Stop at this simulated time (a kill in the middle of a motion)."""
    live: bool = False
    """The executive's live tree view while it runs (plain lines off a terminal)."""
    tasks: Path | None = None
    layout: CellLayout | None = None
    slice_s: float = 0.5
    """The longest step of a motion between two executive ticks (simulated seconds)."""
    request_watch_s: float | None = 0.02
    """Wall seconds between two looks of the run's request thread at the database and the
    broker (:class:`~depal.run_requests.RequestWatch`): a request made in another process
    is in the run's world within about this long, however long the tick under way. None:
    no thread (requests wait for the next tick's sensor). Only with ``db`` or ``broker``:
    an in-memory database has no other writer."""
    exchange_time: float = 60.0
    """Simulated seconds from a location found full to its trolley exchanged (or the fixed
    shelf emptied by staff)."""
    broker: str | None = None
    """``HOST:PORT`` of the site's MQTT broker (docs/site.md); None: no broker."""
    cell: str | None = None
    """The cell's id on the broker (its topics ``depal/<cell>/…``); needed with ``broker``."""
    broker_wait: float = 5.0
    """Wall seconds to wait for the broker before the run starts (it starts anyway)."""
    broker_flush: float = 10.0
    """Wall seconds to wait at the end for the broker to take the events still queued."""
    catalogue: Path | None = None
    """A product catalogue file loaded instead of the default one (a site's own, or an
    experiment's routing of every case to one trolley); used when the database has none."""


