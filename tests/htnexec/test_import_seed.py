"""`htnexec import-seed` (docs/seed.md): SEED long-term memories to the schema language.

The samples under seed_samples/ are written for these tests: kitchen.prolog holds
every construct SEED's files use, clean.prolog translates without a warning, and
family.prolog is Prolog that is not a SEED file.
"""

from __future__ import annotations

import random
import re
import subprocess
import sys
from pathlib import Path

import pytest

from htnexec.repository import Repository
from htnexec.seed_import import SeedFormatError, Translation, translate

SAMPLES = Path(__file__).parent / "seed_samples"
KITCHEN = SAMPLES / "kitchen.prolog"
CLEAN = SAMPLES / "clean.prolog"
FAMILY = SAMPLES / "family.prolog"
HTNEXEC = Path(sys.executable).parent / "htnexec"
PREAMBLE = ":-op(500,xfy,.).\n:-op(600,fx,-).\n:-op(550,xfy,\\).\n:-op(500,fx,$).\n"


def seed(text: str) -> Translation:
    """Translate a snippet (after SEED's operator preamble); the result must check."""
    tr = translate(PREAMBLE + text, "t.prolog")
    Repository.from_text(tr.text, "t.schema")
    return tr


def schemata(tr: Translation) -> list[str]:
    """The schema statements of the output, comments left out, each on one line."""
    code = "\n".join(ln for ln in tr.text.splitlines() if not ln.startswith("%"))
    return [" ".join(s.split()) for s in re.findall(r"^schema\(.*?\)\.$", code, re.M | re.S)]


def messages(tr: Translation) -> list[str]:
    return [f"{w.line}: {w.message}" for w in tr.warnings]


def cli(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run([str(HTNEXEC), *map(str, args)], capture_output=True, text=True,
                          timeout=60, cwd=cwd)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


# ---------------------------------------------------------------- constructs, one by one

CONSTRUCTS = [
    # names: the \ operator, variables in names, constants of a head, numbers, inversion
    ("schema(a\\b, [], [x.y], []).", "schema(a_b, <>, x.y)."),
    ("schema(ros2\\semaphore\\COLOR\\for\\SECONDS, [], [COLOR.done], []).\n"
     "schema(run, [[ros2\\semaphore\\green\\for\\5, 0, [\"TRUE\"]]], [green.done], []).",
     "schema(run, < (ros2_semaphore_for(green, 5), true) >, green.done)."),
    ("schema(show(_, less), [], [d.x], []).", "schema(show_less(Arg1), <>, d.x)."),
    ("schema(-pick(brick21), [], [brick21.down], []).",
     "schema(inverse_pick_brick21, <>, brick21.down)."),
    ("schema(go, [[walk\\to\\room\\3, 0, []]], [r.in], []).", "(walk_to_room_3, true)"),
    ("schema(p(_Obj), [], [x.y], []).", "schema(p(Obj), <>, x.y)."),
    # dotted names as arguments and as conditions
    ("schema(s, [[solve(seed.winner, string, 1), 0, [\"TRUE\"]]], [seed.done], []).",
     "(solve(\"seed.winner\", string, 1), true)"),
    # releasers
    ("schema(a, [[b, 0, [\"TRUE\"]], [c, 0, []]], [x.y], []).\n"
     "schema(b, [], [b.ok], []).\nschema(c, [], [c.ok], []).",
     "schema(a, < (b, true), (c, true) >, x.y)."),
    ("schema(a(O), [[b, 0, [gripper.free, -gripper.failed, O.near]]], [x.y], []).\n"
     "schema(b, [], [b.ok], []).",
     "(b, gripper.free and not gripper.failed and O.near)"),
    ("schema(r(X), [[b, 0, [val1(X) >= 1.0, val2(X) < -1.0, bool1(X), val3(X) == val4(X)]]],"
     " [X.ok], []).\nschema(b, [], [b.ok], []).",
     "(b, X.val1 >= 1.0 and X.val2 < -1.0 and X.bool1 and X.val3 == X.val4)"),
    ("schema(r(X), [[b, 0, [v(X) =< 2, w(X) \\= red, u(X) = 1, t(X) > - 2]]], [X.ok], []).\n"
     "schema(b, [], [b.ok], []).", "(b, X.v <= 2 and X.w != red and X.u == 1 and X.t > -2)"),
    ("schema(a, [[b, 0, [ready, (x.p ; x.q)]]], [x.y], []).\nschema(b, [], [b.ok], []).",
     "(b, wm.ready and (x.p or x.q))"),
    # goals
    ("schema(g(Obj), [], [gripper.hold(Obj)], []).", "schema(g(Obj), <>, gripper.hold == Obj)."),
    ("schema(p(O, W), [], [on(O, W)], []).", "schema(p(O, W), <>, O.on == W)."),
    ("schema(d(X), [], [dummy(X).goal], []).", "schema(d(X), <>, X.dummy.goal)."),
    ("schema(n, [], [-x.dirty, x.clean], []).", "schema(n, <>, not x.dirty and x.clean)."),
    ("schema(idle, [], [], []).", "schema(idle, <>, false)."),
    ("schema(old, [[b, 0, [\"TRUE\"]]], [x.y]).\nschema(b, [], [b.ok]).",
     "schema(old, < (b, true) >, x.y)."),
    ("schema(two, [[b, 0, []]]).\nschema(b, [], [b.ok]).", "schema(two, < (b, true) >, false)."),
    ("schema(speed\\0.5, [], [x.y], []).", "schema(speed_0_5, <>, x.y)."),
    # emphasis: left out when 0, the third element otherwise
    ("schema(e(Box), [[b, 0, []], [b, 0.5, []], [b, -1, []], [b, Box.priority + 1, []],"
     " [b, Box.p * 2 + 1, []]], [x.y], []).\nschema(b, [], [b.ok], []).",
     "schema(e(Box), < (b, true), (b, true, 0.5), (b, true, -1), (b, true, Box.priority + 1),"
     " (b, true, (Box.p * 2) + 1) >, x.y)."),
    # sequences: explicit preconditions on the previous step's goal
    ("schema(t, [[softSequence([a(1), b, c]), 0, [\"TRUE\"]]], [c.ok], []).\n"
     "schema(a(N), [], [N.a_ok], []).\nschema(b, [], [b.ok], []).\nschema(c, [], [c.ok], []).",
     "schema(t, < (a(1), true), (b, n1.a_ok), (c, b.ok) >, c.ok)."),
    ("schema(t(X), [[hardSequence([a(X), b], t.X), 2, [X.seen]]], [b.ok], []).\n"
     "schema(a(N), [], [N.a_ok], []).\nschema(b, [], [b.ok], []).",
     "schema(t(X), < (a(X), X.seen, 2), (b, X.seen and X.a_ok, 2) >, b.ok)."),
    ("schema(w, $[[a(s), 0, [\"TRUE\"]], [b, 0, []], [c, 0, [sink.free]]], [c.ok], []).\n"
     "schema(a(N), [], [N.a_ok], []).\nschema(b, [], [b.ok], []).\nschema(c, [], [c.ok], []).",
     "schema(w, < (a(s), true), (b, s.a_ok), (c, sink.free and b.ok) >, c.ok)."),
    ("schema(t, [[hardSequence([a, hardSequence([b, c]), a]), 0, []]], [x.y], []).\n"
     "schema(a, [], [a.ok], []).\nschema(b, [], [b.ok], []).\nschema(c, [], [c.ok], []).",
     "schema(t, < (a, true), (b, a.ok), (c, a.ok and b.ok), (a, c.ok) >, x.y)."),
    # resolution: the first schema whose head unifies, as Prolog does
    ("schema(timer(V, true, _), [], [V], []).\nschema(timer(_, _, _), [], [], []).\n"
     "schema(u, [[timer(x.done, true, 3), 0, []], [timer(x.done, false, 3), 0, []]], [x.y], []).",
     "schema(u, < (timer_true(\"x.done\", 3), true), (timer(\"x.done\", false, 3), true) >, x.y)."),
    ("schema(m, [[ask(Who), 0, []]], [x.y], []).", "schema(ask(Arg1), <>, false)."),
    # SEED's built-ins stay concrete primitives
    ("schema(q, [[forget(alive), 0, [\"TRUE\"]]], [x.y], []).", "schema(forget(Arg1), <>, false)."),
    ("schema(c, [[compete(light.c, string, red, 0.1), 0.1, [-light.ok]]], [x.y], []).\n"
     "schema(compete(_, string, X, _), [], [], [color(X)]).",
     "(compete_string(\"light.c\", red, 0.1), not light.ok, 0.1)"),
    ("schema(o(T), [[hardSequence([T, b]), 0, []]], [x.y], []).\nschema(b, [], [b.ok], []).",
     "schema(o(T), < (seed_call(T), true), (b, false) >, x.y)."),
]


@pytest.mark.parametrize(("text", "expected"), CONSTRUCTS)
def test_each_construct_maps_and_checks(text, expected):
    got = "\n".join(schemata(seed(text)))
    assert expected in got, got


WARNINGS = [
    ("schema(idle, [], [], []).", "5: idle is not teleological (no goal): no counterpart"),
    ("schema(c(X), [], [X.ok], [color(X)]).", "5: regulations [color(X)] have no counterpart"),
    ("schema(q, [[forget(alive), 0, []]], [x.y], []).",
     "5: forget is SEED's built-in behaviour that removes a node"),
    ("schema(s, [[solve(a.b, string, 1), 0, []]], [x.y], []).", "5: solve is SEED's built-in"),
    ("schema(c, [[compete(a.b, string, red, 1), 0, []]], [x.y], []).",
     "5: compete is SEED's built-in"),
    ("schema(m, [[ask(Who), 0, []]], [x.y], []).",
     "5: ask(Who) has no schema in this file: added as the concrete primitive ask/1"),
    ("schema(m, [[ask(Who), 0, []]], [x.y], []).",
     "5: variable Who has no value here (it is not in the head)"),
    ("schema(o(T), [[T, 0, []]], [x.y], []).", "5: the behaviour T is a variable"),
    ("schema(show(less), [], [d.x], []).\nschema(r(M), [[show(M), 0, []]], [M.ok], []).",
     "6: which schema show(M) names depends on M at run time: took show(less) (line 5)"),
    ("schema(t(V), [], [V], []).", "5: V is not a fact about the world"),
    ("schema(i(O), [[go(O.pre), 0, []]], [x.y], []).\nschema(go(_), [], [g.ok], []).",
     "5: argument O.pre is a term built from variables at run time"),
    ("schema(t, [[hardSequence([a, b]), 0, []]], [x.y], []).\nschema(a, [], [], []).\n"
     "schema(b, [], [b.ok], []).", "5: step a of the hard sequence has no goal"),
    ("schema(e, [[b, E, []]], [x.y], []).\nschema(b, [], [b.ok], []).",
     "5: emphasis E has no counterpart"),
    ("schema(d, [], [dummy(1).goal], []).", "5: 1 cannot name an entity in a condition"),
    ("schema(d(X), [], [f(X, Y, Z)], []).", "5: in f(X, Y, Z) only the first argument"),
    ("schema(r, [], [x.y], []).\nschema(-S, L, G, R) :- inverse(S, I), schema(I, L, G, R).",
     "6: a schema computed by a Prolog rule"),
    ("inverse(a, b).\ninverse(b, a).\nschema(r, [], [x.y], []).",
     "5: Prolog predicate inverse/2 (2 clause(s)) is not a schema"),
    (":- initialization(main).\nschema(r, [], [x.y], []).",
     "5: directive :- initialization(main). has no counterpart"),
]


@pytest.mark.parametrize(("text", "expected"), WARNINGS)
def test_each_construct_without_a_counterpart_is_warned_with_its_line(text, expected):
    tr = seed(text)
    assert any(m.startswith(expected) for m in messages(tr)), messages(tr)
    line = int(expected.split(":")[0])
    assert f"% warning (line {line}): {expected.split(': ', 1)[1]}" in tr.text


def test_a_clean_file_has_no_warning():
    tr = seed("schema(a, [[b, 0, [\"TRUE\"]]], [b.ok], []).\nschema(b, [], [b.ok], []).")
    assert tr.warnings == []


def test_seed_helpers_and_op_directives_are_skipped_silently():
    tr = seed(":-op(500,xfy,*.*).\n.(L, R, L *.* R).\n:-dynamic schema/4.\n"
              "getSemantics(X):-\n\tyield([],_),\n\tschema(X,SemDef,_),\n\tyield(SemDef,_),!.\n"
              "absLevel(S,0):-schema(S,[]). %concrete\nschema(r, [], [x.y], []).")
    assert tr.warnings == []
    assert "getSemantics" not in tr.text and "%concrete" not in tr.text


def test_an_op_directive_of_the_file_is_applied():
    tr = seed(":- op(560, xfy, ~>).\nschema(a~>b, [], [x.y], []).")
    assert "schema(a_b, <>, x.y)." in schemata(tr)


def test_names_are_unique_and_keep_the_seed_name_in_a_comment():
    tr = seed("schema(clean\\X, [], [X.c], []).\nschema(clean(X), [], [X.d], []).\n"
              "schema(u, [[clean\\x, 0, []], [clean(y), 0, []]], [x.y], []).")
    assert schemata(tr)[:2] == ["schema(clean(X), <>, X.c).", "schema(clean_2(X), <>, X.d)."]
    assert "schema(u, < (clean(x), true), (clean_2(y), true) >, x.y)." in schemata(tr)
    assert "% SEED schema clean\\X (line 5):" in tr.text
    assert "% SEED schema clean(X) (line 6):" in tr.text


def test_string_arguments_and_odd_atoms_are_quoted():
    tr = seed("schema(a, [[say('Hello world', \"hi \\\"you\\\"\", [x, y], 3), 0, []]], [x.y], []).")
    assert "(say(\"Hello world\", \"hi \\\"you\\\"\", \"[x, y]\", 3), true)" in schemata(tr)[0]


def test_keyword_entities_are_renamed():
    tr = seed("schema(a, [], [true.x, not.y], []).")
    assert "schema(a, <>, true_.x and not_.y)." in schemata(tr)


# ---------------------------------------------------------------- comments


def test_comments_stay_next_to_their_schema():
    tr = translate(KITCHEN.read_bytes(), str(KITCHEN))
    text = tr.text
    # the comment just above a schema comes right before its block
    assert "% alive: loaded at start, it never ends\n% SEED schema alive (line 31):" in text
    # comments inside a schema stay in its SEED text
    assert "%       %[gui,0,[\"TRUE\"]]," in text
    # a commented-out schema and section titles stay where they were
    assert "%schema(serve\\tea, [\n%   [boil(water),0,[\"TRUE\"]] ],\n%   [], [] )." in text
    assert text.index("%% GRASPING") < text.index("% SEED schema pick(Obj)")
    # a block comment becomes % lines; a left-out helper's comment goes with it
    assert "% /* A block comment,\n%    over two lines. */" in text
    assert "server predicates" not in text and "getSemantics" not in text


# ---------------------------------------------------------------- the samples


def test_the_kitchen_sample_maps_every_construct():
    tr = translate(KITCHEN.read_bytes(), str(KITCHEN))
    repo = Repository.from_text(tr.text, "kitchen.schema")
    got = schemata(tr)
    for expected in [
        "schema(alive, < (perception, true), (serve_tea(2), kitchen.request, 0.5) >, false).",
        "schema(serve_tea(N), < (boil(water), true), (steep(N), water.hot),"
        " (pour(N), N.steep.done) >, tea.served).",
        "schema(pour(N), <>, N.cups >= 1.0).",
        "schema(pick(Obj), < (approach(Obj), gripper.free, 1),"
        " (close_gripper, not gripper.failed and Obj.near) >, gripper.hold == Obj).",
        "schema(tidy(Cup), < (pick(Cup), Cup.seen, Cup.priority + 1),"
        " (place(Cup, shelf), Cup.seen and gripper.hold == Cup, Cup.priority + 1) >, Cup.stored).",
        "schema(wipe_table, < (fetch(sponge), true), (scrub(table), sponge.held),"
        " (rinse(sponge), sink.free and table.clean) >, table.clean).",
        "schema(check_sensor(X), < (calibrate(X), X.val1 >= 1.0 and X.val2 < -1.0 and X.bool1"
        " and X.val3 == X.val4) >, X.calibrated).",
        "schema(wait_for_guest, < (perception, true) >, guest.arrived).",
        "schema(choose_light, < (solve(\"light.color\", string, 1), true),"
        " (compete_string(\"light.color\", green, 0.1), light.ok, 0.1),"
        " (compete_string(\"light.color\", red, 0.1), not light.ok, 0.2) >, false).",
        "schema(compete_string(Arg1, X, Arg4), <>, false).",
        "schema(clean(Obj), < (scrub(Obj), true) >, Obj.clean).",
        "schema(clean_2(Obj), < (rinse(Obj), true) >, not Obj.dirty).",
        "schema(once(Task), < (seed_call(Task), true), (forget(\"once(Task)\"), false) >, false).",
        "schema(perception, <>, false).",
    ]:
        assert expected in got, expected
    names = [name for name, _ in repo.schemata]
    assert all(re.fullmatch(r"[a-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*", n) for n in names), names
    assert len(got) == len(repo.schemata) == tr.schemata
    assert "hardSequence" not in "\n".join(got) and "softSequence" not in "\n".join(got)
    lines = {w.line for w in tr.warnings}
    assert {31, 103, 110, 113, 123, 126, 130, 132} <= lines


def test_the_translation_is_deterministic():
    data = KITCHEN.read_bytes()
    assert translate(data, "k.prolog") == translate(data, "k.prolog")


# ---------------------------------------------------------------- the command


def test_cli_clean_file_exits_0_and_the_output_checks(tmp_path):
    proc = cli("import-seed", CLEAN)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().endswith("clean.prolog: 3 schemata, 0 warning(s)")
    assert "schema(fetch(Cup), <" in proc.stdout
    out = tmp_path / "clean.schema"
    proc = cli("import-seed", CLEAN, "-o", out)
    assert proc.returncode == 0 and proc.stdout == ""
    assert "written to" in proc.stderr
    check = cli("check", out)
    assert check.returncode == 0 and "0 error(s), 0 warning(s)" in check.stdout


def test_cli_warnings_exit_1_with_file_and_line(tmp_path):
    out = tmp_path / "kitchen.schema"
    proc = cli("import-seed", KITCHEN, "--output", out, cwd=SAMPLES)
    assert proc.returncode == 1
    warnings = proc.stderr.splitlines()[:-1]
    assert warnings and all(re.match(rf"{re.escape(str(KITCHEN))}:\d+: warning: ", w)
                            for w in warnings), warnings
    assert f"{KITCHEN}:110: warning: regulations [color(X)] have no counterpart" in proc.stderr
    check = cli("check", out)
    assert check.returncode == 0, check.stderr


BAD = {
    "truncated": (KITCHEN.read_bytes()[:KITCHEN.read_bytes().index(b"[approach(Obj)")],
                  r"58:19: this '\[' is never closed: the file ends first"),
    "truncated_between": (b"schema(a, [], [x.y], [])", r"1:1: this clause has no final '\.'"),
    "unbalanced": (b"schema(a, [[b, 0, []]]], [x.y], []).\n", r"1:23: '\]' does not close the '\('"),
    "unbalanced_end": (b"schema(a, [[b, 0, [x.y]], [x.y], [].\nschema(b, [], [], []).\n",
                       r"1:11: this '\[' is not closed before the '\.' that ends the clause at"
                       r" line 1"),
    "open_string": (b"schema(a, [[b, 0, [\"TRUE]]], [], []).\n",
                    r"1:20: this string is not closed on its line"),
    "open_comment": (b"schema(a, [], [x.y], []).\n/* no end\n", r"2:1: this '/\*' comment"),
    "binary": (bytes(range(256)) * 4, r"1: a binary file \(a NUL byte\)"),
    "latin1": ("schema(caf\xe9, [], [], []).\n".encode("latin-1"), r"1: not UTF-8 text"),
    "empty": (b"", r"1: no schema\(Name, Subtasks, Goal\[, Regulations\]\) fact: not a SEED"),
    "comments_only": (b"% nothing here\n", r"1: no schema\(.*the file has no clauses"),
    "not_seed": (FAMILY.read_bytes(), r"1: no schema\(.*its first clause, parent/2, is at line 2"),
    "bad_entry": (b"schema(a, [b, c], [], []).\n", r"1: a subtask of schema a must be \[Behaviour"),
    "bad_list": (b"schema(a, b, [], []).\n", r"1: the subtasks of schema a must be a list"),
    "deep": (b"schema(a, " + b"[" * 5000 + b"]" * 5000 + b", [], []).\n", r"nested too deeply"),
    "long_chain": (b"schema(a, [[" + b"+".join([b"x"] * 5000) + b", 0, []]], [], []).\n",
                   r"nested too deeply"),
    "syntax": (b"schema(a, [], [x.y], []) schema(b, [], [], []).\n",
               r"1:26: unexpected 'schema': an operator or ',' missing\?"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_cli_bad_input_exits_2_with_one_clear_line(tmp_path, case):
    data, pattern = BAD[case]
    f = tmp_path / "bad.prolog"
    f.write_bytes(data)
    out = tmp_path / "bad.schema"
    proc = cli("import-seed", f, "-o", out)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == "" and not out.exists()
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert re.match(rf"htnexec: error: {re.escape(str(f))}:\d+(:\d+)?: ", lines[0]), lines[0]
    assert re.search(pattern, lines[0]), lines[0]


def test_cli_unreadable_input_and_unwritable_output_exit_2(tmp_path):
    for target, why in [(tmp_path / "none.prolog", "no such file"), (tmp_path, "a folder")]:
        proc = cli("import-seed", target)
        assert proc.returncode == 2 and proc.stderr == f"htnexec: error: {target}: cannot read it ({why})\n"
    proc = cli("import-seed", CLEAN, "-o", tmp_path / "no" / "such" / "dir.schema")
    assert proc.returncode == 2
    assert proc.stderr.startswith("htnexec: error: ") and "cannot write it" in proc.stderr
    same = tmp_path / "same.prolog"
    same.write_bytes(CLEAN.read_bytes())
    proc = cli("import-seed", same, "-o", same)
    assert proc.returncode == 2 and "the SEED file itself" in proc.stderr
    assert same.read_bytes() == CLEAN.read_bytes()


def test_cli_help_describes_the_command():
    proc = cli("import-seed", "--help")
    assert proc.returncode == 0 and "-o OUT.schema, --output OUT.schema" in proc.stdout


def test_the_api_raises_one_error_with_the_line():
    with pytest.raises(SeedFormatError) as e:
        translate("schema(a, [], [x.y], []).\nschema(b, [[c, 0, [x]], [], []).\n", "f.prolog")
    assert (e.value.file, e.value.line) == ("f.prolog", 2)


def test_every_prefix_and_mutation_is_an_error_or_a_checked_translation():
    data = KITCHEN.read_bytes()
    cases = [data[:n] for n in range(0, len(data), 37)]
    rnd = random.Random(7)
    for _ in range(300):
        d = bytearray(data)
        for _ in range(rnd.randint(1, 3)):
            i = rnd.randrange(len(d))
            d[i:i + rnd.randint(0, 1)] = bytes([rnd.choice(b"()[]{},.|%\"'-\\$=<>!;_Xa1 \n")])
        cases.append(bytes(d))
    translated = 0
    for d in cases:
        try:
            tr = translate(d, "f.prolog")
        except SeedFormatError as e:
            assert "\n" not in str(e) and e.line >= 1
            continue
        Repository.from_text(tr.text, "f.schema")
        translated += 1
    assert translated > 20
