"""Pictures of a tree: indented text, the JSON tree (docs/live.md), Graphviz dot and Mermaid.

Colours and shapes follow the paper's Fig. 3: green enabled, blue accomplished,
red disabled; abstract nodes dashed (hollow marker), concrete nodes solid.
"""

from __future__ import annotations

import json
from typing import Any

from .tree import Node, NodeState, Tree

__all__ = ["STATE_STYLE", "to_dict", "to_dot", "to_json", "to_mermaid", "to_text"]

# state → (rich style, graphviz colour)
STATE_STYLE: dict[str, tuple[str, str]] = {
    "enabled": ("green", "#2e9e44"),
    "accomplished": ("blue", "#2f6fd0"),
    "disabled": ("red", "#d03030"),
    "running": ("bold yellow", "#d89a00"),
    "waiting": ("magenta", "#a040c0"),
    "failed": ("bold white on red", "#800000"),
}


def _state(n: Node) -> str:
    s = n.state
    return s.value if isinstance(s, NodeState) else "disabled"


def node_dict(n: Node) -> dict[str, Any]:
    d: dict[str, Any] = {
        "name": n.name,
        "args": list(n.vals),
        "kind": n.plan.schema.kind,
        "pre": n.pre_text,
        "post": n.post_text,
        "state": _state(n),
        "children": [node_dict(c) for c in n.children or ()],
    }
    if n.loop is not None:
        d["loop"] = n.loop.path
    elif n.children is None and not n.plan.schema.concrete:
        d["expanded"] = False
    if n.emph is not None:
        d["emphasis"] = n.emphasis_text
        d["emphasis_value"] = n.emphasis  # with its ancestors'
    if n.waiting_for is not None:
        d["waiting_for"] = n.waiting_for
    if n.reason and n.failed:
        d["reason"] = n.reason
    return d


def to_dict(tree: Tree) -> dict[str, Any]:
    return {"task": tree.task, "root": node_dict(tree.root)}


def to_json(tree: Tree, indent: int | None = 2) -> str:
    return json.dumps(to_dict(tree), indent=indent, ensure_ascii=False)


def marker(n: Node) -> str:
    """Hollow for abstract (the paper's dashed ovals), solid for concrete."""
    if n.loop is not None:
        return "↺"
    return "●" if n.plan.schema.concrete else "○"


def _label(n: Node) -> str:
    extra = ""
    if n.loop is not None:
        extra = f" ↺ {n.loop.call}"
    elif n.children is None and not n.plan.schema.concrete:
        extra = " … (grows when enabled)"
    if n.emph is not None:
        extra += f"  ⚑ {n.emphasis_text} = {n.emphasis:g}"
    if n.waiting_for:
        extra += f" waiting for {n.waiting_for}"
    if n.failed and n.reason:
        extra += f" — {n.reason}"
    return extra


def to_text(tree: Tree, color: bool = False, mark: Node | None = None) -> str:
    """An indented tree: marker, call, state, and the precondition on the edge.

    ``mark`` points at one node (``◀`` after its line): the one a failed test is about.
    """
    if color:
        from rich.console import Console

        console = Console(record=True, force_terminal=True, width=200, color_system="standard")
        console.print(to_rich(tree))
        return console.export_text(styles=True).rstrip("\n")
    lines: list[str] = []

    def walk(n: Node, prefix: str, last: bool, root: bool) -> None:
        conn = "" if root else ("└─ " if last else "├─ ")
        pre = "" if root or n.pre_text == "true" else f"  [{n.pre_text}]"
        line = f"{prefix}{conn}{marker(n)} {n.call}  {_state(n)}{pre}{_label(n)}"
        lines.append(line + "   ◀" if n is mark else line)
        kids = n.children or []
        child_prefix = prefix + ("" if root else ("   " if last else "│  "))
        for i, c in enumerate(kids):
            walk(c, child_prefix, i == len(kids) - 1, False)

    walk(tree.root, "", True, True)
    return "\n".join(lines)


def rich_label(n: Node) -> Any:
    from rich.text import Text

    state = _state(n)
    style = STATE_STYLE.get(state, ("", ""))[0]
    t = Text()
    t.append(marker(n) + " ", style=style)
    t.append(n.call, style=style + (" italic" if not n.plan.schema.concrete else " bold"))
    t.append(f"  {state}", style=style)
    if n.parent is not None and n.pre_text != "true":
        t.append(f"  [{n.pre_text}]", style="dim")
    extra = _label(n)
    if extra:
        t.append(extra, style="dim")
    return t


def to_rich(tree: Tree) -> Any:
    from rich.tree import Tree as RichTree

    def build(n: Node, parent: Any) -> None:
        for c in n.children or ():
            build(c, parent.add(rich_label(c)))

    top = RichTree(rich_label(tree.root), guide_style="dim")
    build(tree.root, top)
    return top


def _dot_id(n: Node) -> str:
    return "n" + "_".join(str(i) for i in n.order) if n.order else "root"


def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(tree: Tree, legend: bool = False) -> str:
    """Graphviz, as the paper's Fig. 3: dashed ovals abstract, solid ovals concrete,
    colours by state, edge labels the preconditions (green when true, red when false).

    ``legend`` adds a key of the colours and line styles (pictures for documents).
    """
    out = [
        f"digraph {_q(tree.task)} {{",
        '  graph [rankdir=TB, newrank=true, fontname="Helvetica", nodesep=0.25, ranksep=0.55];',
        '  node [shape=ellipse, fontname="Helvetica", penwidth=2];',
        '  edge [fontname="Helvetica", fontsize=10];',
    ]
    for n in tree.nodes():
        colour = STATE_STYLE.get(_state(n), ("", "#888888"))[1]
        style = "solid" if n.plan.schema.concrete else "dashed"
        label = n.call + (f"\\n↺ {n.loop.call}" if n.loop is not None else "")
        out.append(
            f"  {_dot_id(n)} [label={_q(label)}, style={style}, color={_q(colour)}, "
            f"fontcolor={_q(colour)}, tooltip={_q(_state(n))}];"
        )
        if n.parent is not None:
            pre = n.pre_text
            pcolour = "#2e9e44" if n.pre_ok else "#d03030"
            out.append(
                f"  {_dot_id(n.parent)} -> {_dot_id(n)} [label={_q(pre)}, color={_q(pcolour)}, "
                f"fontcolor={_q(pcolour)}];"
            )
    if legend:
        out.extend(_dot_legend())
        # Below the deepest node: an invisible edge pulls the key under the tree.
        deepest = max(tree.nodes(), key=lambda n: len(n.order))
        out.append(f"  {_dot_id(deepest)} -> key_enabled [style=invis];")
    out.append("}")
    return "\n".join(out) + "\n"


def _dot_legend() -> list[str]:
    keys = ["enabled", "accomplished", "disabled", "running", "waiting", "failed"]
    out = [
        "  subgraph cluster_legend {",
        '    label="key"; fontname="Helvetica"; fontsize=11; color="#bbbbbb"; style=rounded;',
        '    node [fontsize=10, height=0.3, penwidth=2];',
    ]
    for k in keys:
        out.append(f'    key_{k} [label={_q(k)}, style=solid, color={_q(STATE_STYLE[k][1])}, '
                   f'fontcolor={_q(STATE_STYLE[k][1])}];')
    out.append('    key_abstract [label="abstract", style=dashed, color="#555555"];')
    out.append('    key_concrete [label="concrete", style=solid, color="#555555"];')
    out.append('    key_pre_true [label="pre true", shape=plaintext, fontcolor="#2e9e44"];')
    out.append('    key_pre_false [label="pre false", shape=plaintext, fontcolor="#d03030"];')
    chain = [f"key_{k}" for k in keys] + ["key_abstract", "key_concrete"]
    out.append("    {rank=same; " + "; ".join([*chain, "key_pre_true", "key_pre_false"]) + "}")
    out.append("    " + " -> ".join(chain) + " [style=invis];")
    out.append('    key_concrete -> key_pre_true [color="#2e9e44", arrowhead=none, minlen=2];')
    out.append('    key_pre_true -> key_pre_false [color="#d03030", arrowhead=none, minlen=2];')
    out.append("  }")
    return out


def to_mermaid(tree: Tree) -> str:
    """A Mermaid flowchart for Markdown docs, with Fig. 3's conventions: rounded
    (stadium) boxes coloured by state, dashed for abstract nodes, preconditions on edges.
    """
    out = ["flowchart TD"]
    for state, (_, colour) in STATE_STYLE.items():
        out.append(f"  classDef {state} stroke:{colour},color:{colour},stroke-width:2px")
    out.append("  classDef abstract stroke-dasharray:5 5")
    for n in tree.nodes():
        nid = _dot_id(n)
        label = _mermaid_text(n.call)
        out.append(f'  {nid}(["{label}"])')
        # One class per statement: "class a x,y" would name a single class "x,y".
        out.append(f"  class {nid} {_state(n)}")
        if not n.plan.schema.concrete:
            out.append(f"  class {nid} abstract")
        if n.parent is not None:
            out.append(f'  {_dot_id(n.parent)} -->|"{_mermaid_text(n.pre_text)}"| {nid}')
    return "\n".join(out) + "\n"


def _mermaid_text(s: str) -> str:
    """Mermaid entity codes for the characters that end a label or an edge text."""
    return (s.replace("#", "#35;").replace('"', "#quot;").replace("|", "#124;")
            .replace("<", "#lt;").replace(">", "#gt;"))
