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
    from depal.experiments.case2_physics import Case2PhysicsResult
    from depal.experiments.stability import StabilityResult
    from depal.experiments.table1 import Table1Result
    from depal.selection.algorithm1 import SelectionResult
    from depal.selection.graph import DependencyGraph

__all__ = ["print_case2", "print_case2_physics", "print_selection", "print_stability",
           "print_table1"]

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


def _minutes(seconds: float | None) -> str:
    """1196 s as the paper writes it, 19'56'', with the seconds beside it."""
    if seconds is None:
        return "-"
    if seconds < 60:
        return f"{seconds:.1f} s"
    m, sec = divmod(round(seconds), 60)
    return f"{m}'{sec:02d}'' ({seconds:.1f} s)"


def _actions(earlier: int) -> str:
    if earlier >= 0:
        return f"{earlier} action{'' if earlier == 1 else 's'} earlier"
    return f"{-earlier} action{'' if earlier == -1 else 's'} later"


def _nth(place: int | None) -> str:
    if place is None:
        return "not stored"
    suffix = "th" if 10 <= place % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(place % 10, "th")
    return f"{place}{suffix}"


def print_case2_physics(console: Console, result: Case2PhysicsResult) -> None:
    """The cell's times and orders beside the paper's 19'56'', 2'28'' and "two earlier"."""
    from depal.experiments.case2_physics import (
        PAPER_ACTIONS_EARLIER,
        PAPER_MEAN_CYCLE_S,
        PAPER_SPEED,
        PAPER_TIME_TO_REQUEST_S,
    )
    from depal.experiments.episode import Modality

    requested = ", ".join(f"{b} (p={p:g})" for b, p in result.requests.items())
    console.print(literal(
        f"Case study 2 in the cell: w = {result.w:g}, requested {requested} at 0 s, every "
        f"case to {result.trolley} ({', '.join(result.locations)})"))
    console.print(literal(
        f"labels {result.labels}, trolley exchange time {result.exchange_time:g} s, "
        f"seed {result.seed}, {result.pallet}"))
    table = Table(title_justify="left")
    table.add_column("", justify="left")
    table.add_column(f"paper ({PAPER_SPEED:g})", justify="right", style="dim")
    for run in result.runs:
        table.add_column(f"cell at {run.speed:g}", justify="right")
    n = len(result.predicted.order(Modality.H_ONLY))
    per_run = [(run, {r["box"]: r for r in result.requested(run)}) for run in result.runs]
    for box in result.requests:
        base = per_run[0][1][box]["place_h_only"] if per_run else n
        paper_place = base - PAPER_ACTIONS_EARLIER
        table.add_row(f"time to {box} stored", _minutes(PAPER_TIME_TO_REQUEST_S),
                      *(_minutes(req[box]["stored_s"]) for _, req in per_run))
        table.add_row(
            f"{box} stored", f"{_nth(paper_place)} ({_actions(PAPER_ACTIONS_EARLIER)})",
            *(f"{_nth(req[box]['place'])} ({_actions(req[box]['actions_earlier'])})"
              if req[box]["place"] is not None else "not stored" for _, req in per_run))
        table.add_row(f"per store up to {box}",
                      f"{PAPER_TIME_TO_REQUEST_S / paper_place:.1f} s",
                      *(f"{req[box]['per_store_s']:.1f} s" if req[box]["per_store_s"]
                        else "-" for _, req in per_run))
    table.add_row("mean cycle (SUMMARY)", _minutes(PAPER_MEAN_CYCLE_S),
                  *(_minutes(run.summary.mean_cycle_s) for run in result.runs))
    table.add_row("simulated time / cases", "",
                  *(_minutes(run.per_case_s) for run in result.runs))
    table.add_row("simulated time", "", *(_minutes(run.summary.sim_time_s)
                                          for run in result.runs))
    table.add_row(f"cases in {result.trolley}", f"{n} of {n}",
                  *(f"{len(result.in_trolley(run))} of {n}" for run in result.runs))
    table.add_row("trolley exchanges", "none", *(
        f"{len(run.summary.exchanges)}" + (" (full at " + ", ".join(
            f"{e.full_s:.0f}" for e in run.summary.exchanges) + " s)"
            if run.summary.exchanges else "") for run in result.runs))
    table.add_row("collapses", "", *(str(run.summary.collapses) for run in result.runs))
    table.add_row("wall time", "", *(f"{run.summary.wall_time_s:.1f} s" for run in result.runs))
    console.print(table)

    orders = Table(title="Storing order", title_justify="left")
    orders.add_column("step", justify="right")
    orders.add_column("h only (Alg. 1)")
    orders.add_column("h + l (Alg. 1)")
    for run in result.runs:
        orders.add_column(f"cell at {run.speed:g}")
    columns = [result.predicted.order(Modality.H_ONLY), result.predicted.order(Modality.H_PLUS_L),
               *(run.order for run in result.runs)]
    for k in range(max(len(c) for c in columns)):
        cells: list[RenderableType] = [str(k + 1)]
        for column in columns:
            name = column[k] if k < len(column) else ""
            cells.append(literal((name, "bold" if name in result.requests else "")))
        orders.add_row(*cells)
    console.print(orders)
    for run, req in per_run:
        for box, r in req.items():
            if r["place"] is None:
                continue  # listed with the cases not stored
            verdict = "as in the paper" if r["as_in_paper"] else (
                f"the paper: {PAPER_ACTIONS_EARLIER}")
            console.print(literal(
                f"speed {run.speed:g}: {box} stored {_nth(r['place'])}, {_nth(r['place_h_only'])}"
                f" by h alone, {_nth(r['place_predicted'])} predicted with the request: "
                f"{_actions(r['actions_earlier'])} ({verdict})"))
        for box, reason in run.summary.failed:
            console.print(literal((f"speed {run.speed:g}: {box} not stored: {reason}", "red")))
        for box, where in run.misplaced.items():
            console.print(literal((f"speed {run.speed:g}: {box} came to rest {where}", "red")))


def print_stability(console: Console, result: StabilityResult, seconds: float) -> None:
    """Each strategy's waits beside what it left standing, one row each."""
    data = result.to_json()
    jolt = f", jolt test {data['jolt_g']:g} g" if data["jolt_g"] else ""
    table = Table(
        title=f"Stability: {data['runs']} pallets, seed {data['seed']}"
              f"{' in physics' if data['physics'] else ''}{jolt}",
        title_justify="left")
    columns = ["strategy", "actions to request", "requests", "pillars / state",
               "runs w/ pillars", "collapses", "underhung / state"]
    if data["jolt_g"]:
        columns += ["fragile / state", "runs w/ fragile"]
    for name in columns:
        table.add_column(name, justify="left" if name == "strategy" else "right")
    for k, row in enumerate(data["arms"]):
        wait, pillars = row["actions_to_request"], row["pillars_per_state"]
        runs_with = sum(1 for run in result.per_arm(k) if any(run.pillars))
        cells = [row["arm"], f"{wait['avg']:.2f} ± {wait['std']:.2f}", str(wait["n"]),
                 f"{pillars['avg']:.3f}", f"{runs_with}/{data['runs']}",
                 str(row["collapses"]["total"]) if data["physics"] else "-",
                 f"{row['underhung_per_state']['avg']:.3f}" if data["physics"] else "-"]
        if data["jolt_g"]:
            cells += [f"{row['fragile_per_state']['avg']:.2f}",
                      f"{row['runs_with_fragile']}/{data['runs']}"]
        table.add_row(*cells)
    console.print(table)
    console.print(f"{seconds:.1f} s of wall time", style="dim")
