"""Seeded random mixed pallets: supermarket cases stacked in layers, every case supported.

Case study 1 needs "random number, positions and sizes of cases" in a fixed volume of
1.6 (y) × 0.8 (x) × 1.0 (z) m. Each layer is a random guillotine partition of the
footprint into case footprints; layers stack until the volume is full, the top one
partly filled. A case may be split in two stacked cases of the layer's height. Cases
are a little smaller than their cell (handling gaps), so no two touch exactly. The
parameters and why they were chosen are in docs/results.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from depal.errors import DataError
from depal.selection.cases import LABEL_FACES, Box
from depal.selection.pallet import Pallet

__all__ = ["PalletSpec", "generate_pallet"]


@dataclass(frozen=True, slots=True)
class PalletSpec:
    """Where the load is and what its cases look like (m, kg/m³)."""

    width_y: float = 1.6
    depth_x: float = 0.8
    height_z: float = 1.0
    front_x: float = 0.9
    """x of the load's face nearest the robot; the load spans y in ±width_y/2."""
    footprint: tuple[float, float] = (0.25, 0.6)
    """Smallest and largest side of a case footprint."""
    split_chance: float = 0.5
    """Chance a cell that could hold two cases is split even though one would fit."""
    layer_height: tuple[float, float] = (0.15, 0.35)
    min_case_height: float = 0.1
    stack_chance: float = 0.25
    """Chance a cell of a layer holds two thinner stacked cases instead of one."""
    top_fill: tuple[float, float] = (0.3, 1.0)
    """Range of the fraction of the top layer's cells that hold a case."""
    gap: float = 0.02
    """Largest handling gap between a case and the edges of its cell."""
    density: tuple[float, float] = (100.0, 400.0)
    max_weight: float = 25.0
    """The heaviest case (kg): what a person may lift by hand (EU guidance), so what a
    supermarket packs; a dense large case is capped to it."""


def _partition(
    rng: np.random.Generator, x0: float, y0: float, dx: float, dy: float, spec: PalletSpec
) -> list[tuple[float, float, float, float]]:
    """Random guillotine cuts of a rectangle into cells with sides in ``spec.footprint``."""
    small, large = spec.footprint
    cells: list[tuple[float, float, float, float]] = []
    stack = [(x0, y0, dx, dy)]
    while stack:
        x, y, sx, sy = stack.pop()
        along_x = sx >= sy  # cut the longer side
        side = sx if along_x else sy
        must = side > large
        can = side >= 2 * small
        if can and (must or rng.random() < spec.split_chance):
            cut = rng.uniform(small, side - small)
            if along_x:
                stack += [(x, y, cut, sy), (x + cut, y, sx - cut, sy)]
            else:
                stack += [(x, y, sx, cut), (x, y + cut, sx, sy - cut)]
            continue
        other = sy if along_x else sx
        if other > large and other >= 2 * small:  # the shorter side may still be too long
            cut = rng.uniform(small, other - small)
            if along_x:
                stack += [(x, y, sx, cut), (x, y + cut, sx, sy - cut)]
            else:
                stack += [(x, y, cut, sy), (x + cut, y, sx - cut, sy)]
            continue
        cells.append((x, y, sx, sy))
    return cells


def generate_pallet(
    seed: int | np.random.Generator, spec: PalletSpec | None = None, *, cases: int | None = None
) -> Pallet:
    """A plausible mixed pallet (validated like any PALLET.json); same seed, same pallet.

    With ``cases``, the first that many cases made (the lowest: every one kept stays
    supported); :class:`DataError` when the load volume holds fewer.
    """
    spec = spec or PalletSpec()
    if cases is not None:
        full = generate_pallet(seed, spec)
        if cases < 1 or cases > len(full.boxes):
            raise DataError(
                f"cases: {cases} must be between 1 and {len(full.boxes)}, what seed "
                f"{seed if isinstance(seed, int) else '(generator)'} makes in a "
                f"{spec.height_z:g} m high load (raise --height for more)")
        return Pallet(boxes=full.boxes[:cases])
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    boxes: list[Box] = []
    z = 0.0
    while spec.height_z - z >= spec.min_case_height:
        height = min(rng.uniform(*spec.layer_height), spec.height_z - z)
        if spec.height_z - z - height < spec.min_case_height:
            height = spec.height_z - z  # a sliver left above would hold no case
        top = z + height >= spec.height_z - 1e-9
        cells = _partition(rng, spec.front_x, -spec.width_y / 2, spec.depth_x, spec.width_y, spec)
        keep = rng.random(len(cells)) < rng.uniform(*spec.top_fill) if top else None
        for k, (x, y, sx, sy) in enumerate(cells):
            if keep is not None and not keep[k]:
                continue
            if height >= 2 * spec.min_case_height and rng.random() < spec.stack_chance:
                lower = rng.uniform(spec.min_case_height, height - spec.min_case_height)
                heights = [lower, height - lower]
            else:
                heights = [height]
            gx, gy = rng.uniform(0, spec.gap, 2)
            ox, oy = rng.uniform(0, 1, 2)
            size_x, size_y = sx - gx, sy - gy
            cx, cy = x + gx * ox + size_x / 2, y + gy * oy + size_y / 2
            bottom = z
            for case_height in heights:
                volume = size_x * size_y * case_height
                boxes.append(
                    Box(
                        id=f"b{len(boxes) + 1}",
                        barcode=_ean13(rng),
                        size=(size_x, size_y, case_height),
                        center=(cx, cy, bottom + case_height / 2),
                        weight=round(min(volume * rng.uniform(*spec.density),
                                         spec.max_weight), 2),
                    )
                )
                bottom += case_height
        z += height
    # the labels from a stream of their own: the same seed gives the same load as before
    faces = np.random.default_rng([int(rng.integers(2**31)), 7]).integers(
        0, len(LABEL_FACES), len(boxes))
    return Pallet(boxes=[b.model_copy(update={"label_face": LABEL_FACES[int(k)]})
                         for b, k in zip(boxes, faces, strict=True)])


def _ean13(rng: np.random.Generator) -> str:
    """A random EAN-13 with an Italian (800) prefix and a valid check digit."""
    digits = [8, 0, 0, *rng.integers(0, 10, 9).tolist()]
    check = (10 - sum(d * (3 if i % 2 else 1) for i, d in enumerate(digits)) % 10) % 10
    return "".join(map(str, digits)) + str(check)
