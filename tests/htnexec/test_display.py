"""Pictures of a tree: text, JSON, Graphviz dot (Fig. 3's conventions), Mermaid."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from htnexec import Repository, Tree, World
from htnexec.cli import main
from htnexec.display import to_dict, to_dot, to_mermaid, to_text

ROOT = Path(__file__).resolve().parents[2]
MID = {"b1": {"approached": True, "taken": True, "known": True}}  # taken and known
HAS_DOT = shutil.which("dot") is not None


@pytest.fixture(scope="module")
def tree() -> Tree:
    t = Tree(Repository.load(ROOT / "tasks" / "store.schema"), "store(b1)")
    t.grow_eager()
    t.evaluate(World(MID).data)
    return t


def test_text_marks_abstract_hollow_concrete_solid_with_states_and_edges(tree):
    text = to_text(tree)
    lines = text.splitlines()
    assert lines[0] == "○ store(b1)  enabled"
    # take and check accomplished (blue), query enabled (green), leave disabled (red)
    assert "├─ ○ take(b1)  accomplished" in text
    assert "├─ ○ check(b1)  accomplished  [b1.taken and not b1.known]" in text
    assert "├─ ○ query(b1)  enabled  [b1.known and not b1.target]" in text
    assert "└─ ○ leave(b1)  disabled  [b1.taken and b1.target]" in text
    assert "│  └─ ● ask_target(b1)  enabled" in text
    assert len(lines) == 12


def test_json_is_the_section5_contract(tree):
    d = to_dict(tree)
    assert d["task"] == "store(b1)"
    root = d["root"]
    assert {k: root[k] for k in ("name", "args", "kind", "pre", "post", "state")} == {
        "name": "store", "args": ["b1"], "kind": "abstract", "pre": "true",
        "post": "b1.stored", "state": "enabled"}
    take = root["children"][0]
    assert take["state"] == "accomplished" and take["children"][1]["pre"] == "b1.approached"
    assert [c["name"] for c in root["children"]] == ["take", "check", "query", "leave"]


def test_dot_follows_fig3(tree):
    dot = to_dot(tree)
    node = {m.group(1): m.group(2) for m in re.finditer(r"^  (\w+) \[label=\"([^\"]+)\"", dot, re.M)}
    assert len(node) == 12
    line = {label: next(ln for ln in dot.splitlines() if f'label="{label}", style' in ln)
            for label in node.values()}
    # dashed ovals abstract, solid concrete
    assert "style=dashed" in line["store(b1)"] and "style=dashed" in line["leave(b1)"]
    assert "style=solid" in line["kr60_grasp(b1)"]
    assert "shape=ellipse" in dot
    # colours by state: green enabled, blue accomplished, red disabled
    assert '"#2e9e44"' in line["query(b1)"] and "tooltip=\"enabled\"" in line["query(b1)"]
    assert '"#2f6fd0"' in line["take(b1)"]
    assert '"#d03030"' in line["leave(b1)"]
    # edge labels are the preconditions, coloured by their truth
    assert re.search(r'-> n1 \[label="b1.taken and not b1.known", color="#d03030"', dot)
    assert re.search(r'-> n2 \[label="b1.known and not b1.target", color="#2e9e44"', dot)


@pytest.mark.skipif(not HAS_DOT, reason="Graphviz's dot is not installed")
@pytest.mark.parametrize("legend", [False, True])
def test_dot_parses_with_graphviz(tree, legend):
    proc = subprocess.run(["dot", "-Tsvg"], input=to_dot(tree, legend=legend).encode(),
                          capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr.decode()
    svg = proc.stdout.decode()
    assert svg.count('class="node"') == 12 + (10 if legend else 0)
    assert "kr60_release(b1)" in svg and "stroke-dasharray" in svg


MERMAID_LINE = re.compile(
    r"flowchart TD"
    r"|  classDef \w+ [\w:#,.\- ]+"
    r'|  \w+\(\["[^"]+"\]\)'
    r"|  class \w+ \w+"
    r'|  \w+ -->\|"[^"|]*"\| \w+'
)


def test_mermaid_is_well_formed(tree):
    """Checked once against mermaid 10's own parser; here, against its grammar's shapes."""
    text = to_mermaid(tree)
    lines = text.splitlines()
    for ln in lines:
        assert MERMAID_LINE.fullmatch(ln), ln
    defined = {ln.split()[1] for ln in lines if ln.startswith("  classDef ")}
    used = {ln.split()[2] for ln in lines if ln.startswith("  class ")}
    assert used <= defined  # one class per statement: "class a x,y" would be a class "x,y"
    ids = [m.group(1) for ln in lines if (m := re.fullmatch(r'  (\w+)\(\[".*"\]\)', ln))]
    assert len(ids) == len(set(ids)) == 12
    assert '  root -->|"b1.taken and not b1.known"| n1' in lines
    assert "  class n3 disabled" in lines and "  class n3 abstract" in lines
    assert "  class n3_0 abstract" not in lines


def test_mermaid_escapes_label_breakers():
    repo = Repository.from_text(
        'schema(go(X), <(step(X), X.mode == "a|b")>, X.done).\nschema(step(X), <>, X.done).')
    t = Tree(repo, 'go("q\\"x")')
    t.grow_eager()
    text = to_mermaid(t)
    assert "#124;" in text and "#quot;" in text
    for ln in text.splitlines():
        assert MERMAID_LINE.fullmatch(ln), ln


def test_show_formats_from_the_cli(tmp_path, capsys):
    world = tmp_path / "w.json"
    world.write_text(json.dumps(MID))
    store = str(ROOT / "tasks" / "store.schema")
    assert main(["show", store, "--task", "store(b1)", "--world", str(world),
                 "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["root"]["children"][2]["state"] == "enabled"
    assert main(["show", store, "--task", "store(b1)", "--format", "mermaid"]) == 0
    assert capsys.readouterr().out.startswith("flowchart TD")


@pytest.mark.skipif(not HAS_DOT, reason="Graphviz's dot is not installed")
@pytest.mark.parametrize("fmt", ["svg", "png"])
def test_show_renders_pictures_through_graphviz(tmp_path, fmt):
    out = tmp_path / f"store.{fmt}"
    assert main(["show", str(ROOT / "tasks"), "--task", "store(b1)", "--format", fmt,
                 "--out", str(out)]) == 0
    data = out.read_bytes()
    assert data.startswith(b"\x89PNG") if fmt == "png" else b"<svg" in data


def test_show_picture_without_graphviz_says_what_to_do(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))  # no dot on this PATH
    code = main(["show", str(ROOT / "tasks"), "--task", "store(b1)", "--format", "png",
                 "--out", str(tmp_path / "x.png")])
    err = capsys.readouterr().err
    assert code == 1
    assert "Graphviz's 'dot' is not installed" in err and "apt-get install graphviz" in err
    assert "--format dot" in err
    assert not (tmp_path / "x.png").exists()
    assert main(["show", str(ROOT / "tasks"), "--task", "store(b1)", "--format", "svg"]) == 2
