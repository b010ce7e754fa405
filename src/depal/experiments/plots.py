"""The paper's figures: Fig. 4 (h over the volume), Fig. 8 (reduction vs w), Fig. 10 (the line).

matplotlib is imported inside each function, with the Agg backend, so that importing
depal stays cheap and plotting works without a display.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from depal.selection.generator import PalletSpec
from depal.selection.scores import H_WEIGHTS

if TYPE_CHECKING:
    from depal.experiments.case2 import Case2Result
    from depal.experiments.stability import StabilityResult
    from depal.experiments.table1 import Table1Result
    from depal.selection.pallet import Pallet

__all__ = ["plot_case2", "plot_priority", "plot_stability", "plot_table1"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_priority(out: str | Path, spec: PalletSpec | None = None, step: float = 0.05) -> None:
    """Fig. 4: h at every point of the load volume, red (taken first) to blue (last).

    x_max is the deepest centre a case can have, the back face of the volume.
    """
    plt = _pyplot()
    spec = spec or PalletSpec()
    xs = np.arange(spec.front_x, spec.front_x + spec.depth_x + 1e-9, step)
    ys = np.arange(-spec.width_y / 2, spec.width_y / 2 + 1e-9, step)
    zs = np.arange(0.0, spec.height_z + 1e-9, step)
    x, y, z = np.meshgrid(xs, ys, zs, indexing="ij")
    wy, wx, wz = H_WEIGHTS
    h = wy * np.abs(y) + wx * (xs.max() - x) + wz * z
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    points = ax.scatter(x, y, z, c=h, cmap="jet", s=6, alpha=0.6, depthshade=False)
    ax.scatter([0], [0], [0], c="k", s=60, marker="^")
    ax.text(0, 0, 0.08, "robot", fontsize=9)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="h(b) over the pallet volume")
    ax.set_xlim(0, spec.front_x + spec.depth_x)
    ax.view_init(elev=22, azim=-135)
    fig.colorbar(points, ax=ax, shrink=0.7, label="h (higher: taken earlier)")
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)


def plot_table1(result: Table1Result, out: str | Path) -> None:
    """Fig. 8: mean reduction of the wait (h-only − h+l, paired per request) against w."""
    from depal.experiments.table1 import PAPER_TABLE1

    plt = _pyplot()
    weights = sorted(result.waits)
    reductions = [result.reductions(w) for w in weights]
    mean = np.array([r.mean() for r in reductions])
    std = np.array([r.std(ddof=1) if r.size > 1 else 0.0 for r in reductions])
    sem = np.array([s / np.sqrt(max(r.size, 1)) for s, r in zip(std, reductions, strict=True)])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.fill_between(weights, mean - std, mean + std, color="tab:blue", alpha=0.15, label="± 1 std")
    ax.errorbar(
        weights,
        mean,
        yerr=1.96 * sem,
        fmt="o-",
        color="tab:blue",
        capsize=4,
        label="this reproduction (95 % CI)",
    )
    paper = [(w, p[0][0] - p[1][0]) for w, p in sorted(PAPER_TABLE1.items())]
    ax.plot(*zip(*paper, strict=True), "s--", color="tab:red", label="paper (Table I)")
    ax.axhline(0, color="k", lw=0.5)
    ax.set(
        xlabel="w",
        ylabel="actions saved per request",
        title=f"Average improvement on request accomplishment ({result.runs} runs per w)",
    )
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)


def plot_case2(pallet: Pallet, result: Case2Result, out: str | Path) -> None:
    """Fig. 10: the line seen from the camera, each case labelled with s before/after the request.

    The camera faces +x, so the robot's +y is on the image's left.
    """
    from matplotlib.patches import Rectangle

    from depal.experiments.episode import Modality
    from depal.selection.algorithm1 import select

    plt = _pyplot()
    before = {b.id: b.s for b in select(pallet.boxes, {}, result.w).boxes}
    after = {b.id: b.s for b in select(pallet.boxes, result.requests, result.w).boxes}
    fig, ax = plt.subplots(figsize=(10, 5))
    for box in pallet.boxes:
        (_, sy, sz), (_, cy, cz) = box.size, box.center
        requested = box.id in result.requests
        ax.add_patch(
            Rectangle(
                (cy - sy / 2, cz - sz / 2),
                sy,
                sz,
                facecolor="#c8a165",
                edgecolor="red" if requested else "#5a3d1a",
                lw=2 if requested else 1,
            )
        )
        ax.text(cy, cz + 0.03, box.id, ha="center", fontsize=10, weight="bold",
                parse_math=False)  # ids are text: a '$' is no TeX
        ax.text(cy, cz - 0.01, f"{before[box.id]:.3f}", ha="center", fontsize=8, color="0.45")
        ax.text(cy, cz - 0.05, f"{after[box.id]:.3f}", ha="center", fontsize=8, color="k")
    ys = [b.center[1] for b in pallet.boxes]
    tops = [b.center[2] + b.size[2] / 2 for b in pallet.boxes]
    ax.set_xlim(max(ys) + 0.4, min(ys) - 0.4)  # camera view: +y on the left
    ax.set_ylim(0, max(tops) + 0.35)
    ax.set_aspect("equal")
    ax.set(xlabel="y (m), seen from the camera", ylabel="z (m)")
    h_order, l_order = result.order(Modality.H_ONLY), result.order(Modality.H_PLUS_L)
    ax.set_title(
        f"w = {result.w:g}, requested {', '.join(result.requests)}: score before "
        "(grey) and after (black) the request",
        fontsize=10,
        parse_math=False,
    )
    for row, (label, order) in enumerate((("h only", h_order), ("h + l", l_order))):
        ypos = max(tops) + 0.25 - 0.1 * row
        ax.text(max(ys) + 0.35, ypos, f"{label}:", fontsize=9, va="center")
        for k, box_id in enumerate(order):
            changed = h_order[k] != l_order[k]
            ax.text(
                max(ys) + 0.05 - k * (max(ys) - min(ys) + 0.3) / len(order),
                ypos,
                box_id,
                fontsize=9,
                va="center",
                color="red" if changed else "k",
                parse_math=False,
            )
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)


def plot_stability(result: StabilityResult, out: str | Path) -> None:
    """Actions to a request against what was left standing: pillars per state (left) and
    collapses per run, or fragile cases per state with the jolt test (right)."""
    plt = _pyplot()
    data = result.to_json()
    right = "fragile_per_state" if data["jolt_g"] else "collapses"
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    colours = {"h_only": "tab:blue", "h_plus_l": "tab:orange", "stable": "tab:green"}
    for row in data["arms"]:
        x = row["actions_to_request"]["avg"]
        ys = (row["pillars_per_state"]["avg"],
              row[right]["avg"] if right == "fragile_per_state"
              else row["collapses"]["per_run"]["avg"])
        for ax, y in zip(axes, ys, strict=True):
            ax.scatter([x], [y], color=colours[row["strategy"]], s=40, zorder=3)
            ax.annotate(row["arm"], (x, y), textcoords="offset points", xytext=(4, 4),
                        fontsize=8)
    axes[0].set_ylabel("pillars standing per state (Fig. 9)")
    axes[1].set_ylabel("fragile cases per state (jolt test)" if right == "fragile_per_state"
                       else "collapses per run (physics)")
    for ax in axes:
        ax.set_xlabel("cases stored before the requested one (mean)")
        ax.grid(alpha=0.3)
    fig.suptitle(f"Strategies on {data['runs']} case-study-1 pallets (seed {data['seed']})")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
