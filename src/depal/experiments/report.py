"""What depal's commands show a person: rich tables of scores, sequences and results.

Rendering only; every number comes from :mod:`depal.selection` or
:mod:`depal.experiments`. The JSON contracts are produced elsewhere (``to_json``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from rich.console import Console, RenderableType
from rich.table import Table

from depal.display import literal

if TYPE_CHECKING:
    from depal.experiments.case2 import Case2Result
    from depal.experiments.table1 import Table1Result
    from depal.selection.algorithm1 import SelectionResult
    from depal.selection.graph import DependencyGraph

__all__ = ["print_case2", "print_selection", "print_table1"]

#: Edges listed in full up to this many; past it a count and a pointer to --json.
MAX_EDGES_SHOWN = 40


def print_selection(
    console: Console,
    result: SelectionResult,
    graph: DependencyGraph,
    requests: Mapping[str, float],
) -> None:
    """Per box h, l, s before and after the requests (Fig. 10's labels), G, the choice."""
    w = result.w
    rank = {box_id: k + 1 for k, box_id in enumerate(result.order)}
    table = Table(title=f"Algorithm 1, w = {w:g}", title_justify="left")
    for name in ("rank", "box", "h", "l", "s before", "s", "grasp"):
        table.add_column(name, justify="left" if name in ("box", "grasp") else "right")
    by_id = {b.id: b for b in result.boxes}
    for box_id in result.order:
        b = by_id[box_id]
        if b.grasp is not None:
            grasp = literal(str(b.grasp))
        else:
            grasp = literal(("not checked", "dim") if b.graspable is None else ("no", "red"))
        name = literal((b.id, "bold" if b.id == result.selected else ""))
        if b.id in requests:
            name.append(f" (requested, p={requests[b.id]:g})")
        table.add_row(
            str(rank[b.id]),
            name,
            f"{b.h:.3f}",
            f"{b.l:.3f}",
            f"{(1 - w) * b.h:.3f}",
            f"{b.s:.3f}",
            grasp,
        )
    console.print(table)
    console.print("[dim]s before: the score with no requests, (1 − w) h[/]")
    edges = list(graph.graph.edges(data="kind"))
    edges.sort()
    console.print(f"G: {len(graph.boxes)} boxes, {len(edges)} edges (b1 → b2: b2 on or in front)")
    for tail, head, kind in edges[:MAX_EDGES_SHOWN]:
        console.print(literal(f"  {tail} → {head}  ({kind})"))
    if len(edges) > MAX_EDGES_SHOWN:
        console.print(f"  … and {len(edges) - MAX_EDGES_SHOWN} more (--json lists them all)")
    if result.selected is None:
        console.print("[red]selected: none — no box can be grasped[/]")
    else:
        console.print(literal("selected: ", (result.selected, "bold"), f" ({result.grasp} grasp)"))


def print_table1(console: Console, result: Table1Result, seconds: float) -> None:
    """Table I beside the paper's, and the pillars each modality left standing."""
    from depal.experiments.episode import Modality
    from depal.experiments.table1 import PAPER_TABLE1

    table = Table(
        title=f"Case study 1: cases stored before the requested one ({result.runs} runs per w, "
        f"seed {result.seed})",
        title_justify="left",
    )
    for name in ("w", "h-only avg ± std", "h+l avg ± std", "reduction", "requests"):
        table.add_column(name, justify="right")
    for name in ("paper h-only", "paper h+l", "paper red."):
        table.add_column(name, justify="right", style="dim")
    data = result.to_json()
    for row in data["rows"]:
        h, hl = row["h_only"], row["h_plus_l"]
        paper = PAPER_TABLE1.get(round(row["w"], 6))
        paper_cells = (
            (
                f"{paper[0][0]:.2f} ± {paper[0][1]:.2f}",
                f"{paper[1][0]:.2f} ± {paper[1][1]:.2f}",
                f"{paper[0][0] - paper[1][0]:.2f}",
            )
            if paper
            else ("", "", "")
        )
        table.add_row(
            f"{row['w']:g}",
            f"{h['avg']:.2f} ± {h['std']:.2f}",
            f"{hl['avg']:.2f} ± {hl['std']:.2f}",
            f"{h['avg'] - hl['avg']:.2f}",
            str(h["n"]),
            *paper_cells,
        )
    console.print(table)
    pillars = Table(
        title="Pillars (Fig. 9): mean standing per state (runs with any)",
        title_justify="left",
    )
    for name in ("w", "h-only", "h+l"):
        pillars.add_column(name, justify="right")
    for row in data["stability"]:
        cells = [
            f"{row[m.value]['pillars_per_state']:.3f}  ({row[m.value]['runs_with_pillars']}"
            f"/{result.runs})"
            for m in Modality
        ]
        pillars.add_row(f"{row['w']:g}", *cells)
    console.print(pillars)
    executions = 2 * result.runs * len(data["rows"])
    console.print(f"{executions} executions in {seconds:.1f} s")


def print_case2(console: Console, result: Case2Result) -> None:
    """Both storing sequences with the scores each box had when it was selected."""
    from depal.experiments.episode import Modality

    requested = ", ".join(f"{b} (p={p:g})" for b, p in result.requests.items())
    console.print(literal(f"Case study 2: w = {result.w:g}, requested {requested}"))
    table = Table(title_justify="left")
    table.add_column("step", justify="right")
    for m in Modality:
        table.add_column(f"{m.value}: box", justify="left")
        table.add_column("h  l  s", justify="right")
    rows = zip(*(result.steps[m] for m in Modality), strict=True)
    for k, steps in enumerate(rows, start=1):
        cells: list[RenderableType] = [str(k)]
        for step in steps:
            name = str(step["id"])
            cells.append(literal((name, "bold" if name in result.requests else "")))
            cells.append(f"{step['h']:.3f} {step['l']:.2f} {step['s']:.3f}")
        table.add_row(*cells)
    console.print(table)
    for box in result.requests:
        places = {m: result.order(m).index(box) + 1 for m in Modality}
        console.print(literal(
            f"{box}: stored {places[Modality.H_ONLY]}th by h alone, "
            f"{places[Modality.H_PLUS_L]}th with the request "
            f"({places[Modality.H_ONLY] - places[Modality.H_PLUS_L]} actions earlier)"
        ))
