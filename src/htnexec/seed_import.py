"""``htnexec import-seed``: SEED long-term memory files to the schema language.

SEED, the executive of Caccavale et al.'s robot, keeps its tasks in a Prolog file of
``schema(Name, [[Sub, Emphasis, Releaser], ...], Goal, Regulations).`` facts. This
module reads them (with :mod:`htnexec.seed_prolog`), resolves every subtask to the
first schema its term unifies with, as SEED's Prolog does, and writes one htnexec
schema per SEED schema, the SEED text as a comment above it. docs/seed.md is the
mapping; every construct with no counterpart gets a ``FILE:LINE: warning: ...``.
"""

from __future__ import annotations

import bisect
import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from .seed_prolog import (
    Atom,
    Comp,
    Num,
    Ops,
    PList,
    PVar,
    Reader,
    SeedFormatError,
    Source,
    Str,
    Term,
    has_vars,
    key,
    reassociate,
    rename,
    sig,
    split,
    subst,
    to_text,
    unify,
)

__all__ = ["SeedFormatError", "SeedWarning", "Translation", "run_import", "translate"]

MAX_BYTES = 64 << 20
SPECIAL = {
    "forget": "removes a node from the working memory",
    "remember": "adds a node to the working memory",
    "compete": "competes to write a working-memory variable",
    "solve": "settles the competition for a working-memory variable",
    "rosSolve": "settles a competition and publishes the winner",
    "ltm": "runs a Prolog query on the long-term memory",
}
SEQUENCES = {"hardSequence": "hard sequence", "softSequence": "soft sequence"}
QUIET = {"getSemantics", "getGoal", "getRegulations", "absLevel", "maxAbsLevel",
         "subSchemaList", "."}  # SEED's own helpers for its long-term memory
CMP = {"==": "==", "=": "==", "=:=": "==", "!=": "!=", "\\=": "!=", "\\==": "!=",
       "=\\=": "!=", "<": "<", ">": ">", ">=": ">=", "<=": "<=", "=<": "<="}
NEG = {"-", "\\+", "not"}
KEYWORDS = {"true", "false", "not"}  # cannot open a reference in a condition
NAME = re.compile(r"[a-z][A-Za-z0-9_]*\Z")
VAR = re.compile(r"[A-Z][A-Za-z0-9_]*\Z")
NUMBER = re.compile(r"[+-]?(\d+(\.\d+)?|\.\d+)([eE][+-]?\d+)?\Z")


@dataclass(frozen=True, slots=True)
class SeedWarning:
    line: int
    message: str


@dataclass(slots=True)
class Translation:
    text: str
    warnings: list[SeedWarning]
    schemata: int


def _ident(parts: list[str]) -> str:
    """A readable schema-language name from the pieces of a SEED name."""
    s = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9_]+", "_", "_".join(parts))).strip("_")
    s = s or "seed_task"
    return "n" + s if s[0].isdigit() else s[0].lower() + s[1:]


def _mangle(t: object, parts: list[str], vs: list[tuple[PVar, int]], n: list[int]) -> None:
    """The name pieces and the variables of a SEED name (``a\\b\\X`` → a, b and X)."""
    if isinstance(t, Comp):
        if t.op and t.functor == "-" and len(t.args) == 1:
            parts.append("inverse")
        elif not t.op:
            parts.append(t.functor)
        for a in t.args:
            _mangle(a, parts, vs, n)
    elif isinstance(t, PList):
        for a in (*t.items, *([t.tail] if t.tail is not None else [])):
            _mangle(a, parts, vs, n)
    else:
        n[0] += 1
        if isinstance(t, PVar):
            vs.append((t, n[0]))
        else:
            parts.append(t.name if isinstance(t, Atom) else t.value if isinstance(t, Str)
                         else "m" + t.text[1:] if t.text.startswith("-") else t.text)


def _num(t: Num) -> str:
    return t.text if NUMBER.match(t.text) else repr(t.value)


def _calltext(name: str, args: list[str]) -> str:
    return f"{name}({', '.join(args)})" if args else name


def _items(t: object) -> list[object]:
    return list(t.items) if isinstance(t, PList) else [t]


TRUE, FALSE = ("true",), ("false",)


def _and(*cs: tuple) -> tuple:
    items: list[tuple] = []
    for c in cs:
        if c == FALSE:
            return FALSE
        items += c[1] if c[0] == "and" else [] if c == TRUE else [c]
    return TRUE if not items else items[0] if len(items) == 1 else ("and", items)


def _not(c: tuple) -> tuple:
    return FALSE if c == TRUE else TRUE if c == FALSE else c[1] if c[0] == "not" else ("not", c)


def _fmt(c: tuple, need: int = 0) -> str:
    """A condition as text: or (1) < and (2) < not (3) < a reference or comparison (4)."""
    mine = {"or": 1, "and": 2, "not": 3}.get(c[0], 4)
    text = (c[0] if c in (TRUE, FALSE) else c[1] if c[0] == "atom" else
            "not " + _fmt(c[1], 3) if c[0] == "not" else
            f" {c[0]} ".join(_fmt(i, mine) for i in c[1]))
    return f"({text})" if mine < need else text


def _special(t: object) -> str:
    fn = t.functor if isinstance(t, Comp) else t.name if isinstance(t, Atom) else ""
    return (f"{fn} is SEED's built-in behaviour that {SPECIAL[fn]}: no counterpart, kept as a "
            "concrete primitive for a backend") if fn in SPECIAL else ""


def _sequence(t: object) -> tuple[str, list[object]] | None:
    if isinstance(t, Comp) and t.args and isinstance(t.args[0], PList) and t.args[0].tail is None:
        if t.functor in SEQUENCES and len(t.args) <= 2 and not t.op:
            return SEQUENCES[t.functor], list(t.args[0].items)
        if t.functor == "$" and len(t.args) == 1:
            return "hard sequence", list(t.args[0].items)
    return None


@dataclass(eq=False)
class _Def:
    head: Term
    subs: Term
    goal: object
    regs: object
    line: int
    text: list[str]
    above: list[str] = field(default_factory=list)
    name: str = ""
    params: list[str] = field(default_factory=list)
    vmap: dict[str, str] = field(default_factory=dict)


class _Translator:
    def __init__(self, src: Source) -> None:
        self.src, self.file = src, src.file
        self.warnings: list[SeedWarning] = []
        self.seen: set[SeedWarning] = set()
        self.defs: list[_Def] = []
        self.index: dict[object, list[int]] = {}
        self.taken: set[tuple[str, int]] = set()
        self.stubs: dict[tuple[str, int], tuple[str, int, int, str]] = {}
        self.vmap: dict[str, str] = {}
        self.line, self.fact = 0, None

    def warn(self, message: str) -> None:
        w = SeedWarning(self.line, message)
        if message and w not in self.seen:
            self.seen.add(w)
            self.warnings.append(w)

    def alloc(self, base: str, arity: int) -> str:
        name, k = base, 1
        while (name, arity) in self.taken:
            k += 1
            name = f"{base}_{k}"
        self.taken.add((name, arity))
        return name

    def name(self, d: _Def) -> None:
        """The schema's name and parameters: constants of the head go into the name."""
        parts: list[str] = []
        vs: list[tuple[PVar, int]] = []
        _mangle(d.head, parts, vs, [0])
        used: set[str] = set()
        for v, k in vs:
            if v.name in d.vmap:
                continue
            base = re.sub(r"[^A-Za-z0-9_]", "", v.name).lstrip("_")
            base = f"Arg{k}" if v.anon or not base else base[0].upper() + base[1:]
            nm, i = base, 1
            while nm in used:
                i += 1
                nm = f"{base}_{i}"
            used.add(nm)
            d.params.append(v.name)
            d.vmap[v.name] = nm
        d.name = self.alloc(_ident(parts), len(d.params))

    def resolve(self, t: object) -> tuple[_Def, dict[str, object], str] | None:
        """The first schema whose head unifies with ``t`` (Prolog's clause order)."""
        k = key(t)
        order = range(len(self.defs)) if k is None else sorted(
            self.index.get(k, []) + self.index.get(None, []))
        for i in order:
            s: dict[str, object] = {}
            if unify(rename(self.defs[i].head, f"@{i}"), t, s):
                return self.defs[i], s, f"@{i}"
        return None

    def arg(self, t: object) -> str:
        if isinstance(t, PVar):
            if t.name in self.vmap:
                return self.vmap[t.name]
            self.warn(f"variable {to_text(t)} has no value here (it is not in the head): "
                      f"passed as the string \"{to_text(t)}\"")
            return json.dumps(to_text(t))
        if isinstance(t, Atom):
            return t.name if NAME.match(t.name) else json.dumps(t.name)
        if isinstance(t, Num):
            return _num(t)
        if isinstance(t, Str):
            return json.dumps(t.value, ensure_ascii=True)
        if has_vars(t):
            self.warn(f"argument {to_text(t)} is a term built from variables at run time: no "
                      "counterpart (arguments are constants or variables), passed as a string")
        return json.dumps(to_text(t), ensure_ascii=True)

    def stub(self, t: object, note: str = "") -> str:
        """A call to a behaviour no schema defines: a concrete schema made for it."""
        if isinstance(t, Comp) and not t.op:
            base, args = t.functor, list(t.args)
        else:
            parts: list[str] = []
            vs: list[tuple[PVar, int]] = []
            _mangle(t, parts, vs, [0])
            base, args = "_".join(parts), [v for v, _ in vs]
        k = (base, len(args))
        if k not in self.stubs:
            name = self.alloc(_ident([base]), len(args))
            self.stubs[k] = (name, len(args), self.line, to_text(t))
            if not note:
                self.warn(f"{to_text(t)} has no schema in this file: added as the concrete "
                          f"primitive {name}/{len(args)} for a backend, postcondition false")
        if note:
            self.warn(note)
        return _calltext(self.stubs[k][0], [self.arg(a) for a in args])

    def expand(self, t: object, gate: tuple, emph: str | None, out: list,
               need: bool = False) -> tuple | None:
        """Append the entries for behaviour ``t``; its goal here when ``need``ed (None: none)."""
        seq = _sequence(t)
        if seq is not None:
            kind, items = seq
            if not items:
                self.warn(f"empty {kind} {to_text(t)}: left out")
            goal: tuple | None = TRUE
            for i, e in enumerate(items):
                if goal is None:
                    self.warn(f"step {to_text(items[i - 1])} of the {kind} has no goal: the "
                              "sequence stops there (the next step's precondition is false)")
                goal = self.expand(e, _and(gate, goal or FALSE) if i else gate, emph, out,
                                   need or i < len(items) - 1)
            return goal if items else None
        goal = None
        special = _special(t)
        if isinstance(t, Num | Str):
            self.warn(f"{to_text(t)} is not a behaviour: left out")
            return None
        if isinstance(t, PVar):
            call = self.stub(Comp("seed_call", (t,)), f"the behaviour {to_text(t)} is a variable, "
                             "chosen at run time: no counterpart, called as the concrete "
                             "primitive seed_call")
        elif (r := self.resolve(t)) is not None:
            d, s, tag = r
            bound = sorted(to_text(PVar(n)) for n in s if "@" not in n)
            if bound:
                self.warn(f"which schema {to_text(t)} names depends on {', '.join(bound)} at run "
                          f"time: took {to_text(d.head)} (line {d.line}), the first that matches")
            call = _calltext(d.name, [self.arg(subst(PVar(p + tag), s)) for p in d.params])
            if need and d.goal is not None and _items(d.goal):
                goal = self.cond([subst(rename(g, tag), s) for g in _items(d.goal)])
        else:
            call = self.stub(t, special)
        self.warn(special)
        out.append((call, gate, emph))
        return goal

    def cond(self, lits: list[object]) -> tuple | None:
        """A list of SEED literals as one condition (None: nothing usable in it)."""
        cs = [c for c in map(self.lit, lits) if c is not None]
        return _and(*cs) if cs else None

    def lit(self, t: object) -> tuple | None:
        if isinstance(t, Str) and t.value.strip().upper() in ("TRUE", "FALSE"):
            return TRUE if t.value.strip().upper() == "TRUE" else FALSE
        if isinstance(t, Atom) and t.name in ("true", "false"):
            return TRUE if t.name == "true" else FALSE
        if isinstance(t, PList):
            return self.cond(list(t.items))
        if isinstance(t, Comp) and t.functor in NEG and len(t.args) == 1:
            c = self.lit(t.args[0])
            return None if c is None else _not(c)
        if isinstance(t, Comp) and t.op and t.functor in (",", ";"):
            a, b = self.lit(t.args[0]), self.lit(t.args[1])
            if a is None or b is None:
                return a or b
            return _and(a, b) if t.functor == "," else ("or", [a, b])
        if isinstance(t, Comp) and t.op and t.functor in CMP and len(t.args) == 2:
            a, b = self.operand(t.args[0]), self.operand(t.args[1])
            return None if a is None or b is None else ("atom", f"{a} {CMP[t.functor]} {b}")
        if isinstance(t, Num | Str | PVar) or (isinstance(t, Comp) and t.op and t.functor != "."):
            self.warn(f"{to_text(t)} is not a fact about the world: no counterpart, left out "
                      "of the condition")
            return None
        r = self.ref(t)
        if r is None or r[1] is None:
            return r and ("atom", r[0])
        o = self.operand(r[1])
        return None if o is None else ("atom", f"{r[0]} == {o}")

    def ref(self, t: object) -> tuple[str, object] | None:
        """``e.a.b`` → e.a.b; ``f(S)`` → S.f; ``f(S, O)`` → S.f == O (the O returned)."""
        self.fact = t
        c = self.chain(t)
        if c is None:
            return None
        base, path, extra = c
        return (f"{base}.{'.'.join(path)}" if path else f"wm.{base}"), extra

    def chain(self, t: object) -> tuple[str, list[str], object] | None:
        if isinstance(t, Comp) and t.op and t.functor == "." and len(t.args) == 2:
            c = self.chain(t.args[0])
            return c and self.follow(c, t.args[1])
        if isinstance(t, Comp) and not t.op and t.args:
            c = self.chain(t.args[0])
            return c and self.step(c, t.functor, t.args[1:], t)
        if isinstance(t, PVar):
            if t.name in self.vmap:
                return self.vmap[t.name], [], None
            self.warn(f"variable {to_text(t)} has no value here (it is not in the head): the "
                      "literal that reads it is left out")
            return None
        name = t.name if isinstance(t, Atom) else t.functor if isinstance(t, Comp) else ""
        if name and NAME.match(name) and name not in KEYWORDS:
            return name, [], None
        new = _ident([name or to_text(t)]) + ("_" if name in KEYWORDS else "")
        self.warn(f"{to_text(t)} cannot name an entity in a condition: read as the entity {new}")
        return new, [], None

    def follow(self, c: tuple, r: object) -> tuple[str, list[str], object] | None:
        if isinstance(r, Comp) and r.op and r.functor == "." and len(r.args) == 2:
            c2 = self.follow(c, r.args[0])
            return c2 and self.follow(c2, r.args[1])
        if isinstance(r, Comp) and not r.op:
            return self.step(c, r.functor, r.args, r)
        if isinstance(r, Atom | Num):
            return self.step(c, r.name if isinstance(r, Atom) else r.text, (), r)
        self.warn(f"attribute {to_text(r)} is chosen at run time: no counterpart, the literal "
                  "that reads it is left out")
        return None

    def step(self, c: tuple, attr: str, args: tuple, t: object) -> tuple[str, list[str], object]:
        base, path, extra = c
        if extra is not None or len(args) > 1:
            self.warn(f"in {to_text(self.fact)} only the first argument of a fact is kept (f(S, O) "
                      "reads S.f == O): the others are left out")
        if not (NAME.match(attr) or VAR.match(attr)):
            new = _ident([attr])
            self.warn(f"attribute {attr} of {to_text(t)} is written {new}")
            attr = new
        return base, [*path, attr], args[0] if args else None

    def operand(self, t: object) -> str | None:
        if isinstance(t, Comp) and t.functor == "-" and len(t.args) == 1:
            t = Num(-t.args[0].value, f"-{t.args[0].text}") if isinstance(t.args[0], Num) else t
        if isinstance(t, Num):
            return _num(t)
        if isinstance(t, Str):
            return json.dumps(t.value, ensure_ascii=True)
        if isinstance(t, Atom):
            return t.name if NAME.match(t.name) else json.dumps(t.name, ensure_ascii=True)
        if isinstance(t, PVar):
            c = self.chain(t)
            return c and c[0]
        if isinstance(t, Comp) and t.op and t.functor != ".":
            self.warn(f"{to_text(t)} is computed: no counterpart in a comparison, the literal "
                      "is left out")
            return None
        r = self.ref(t)
        if r is not None and r[1] is not None:
            self.warn(f"{to_text(t)} in a comparison: its argument {to_text(r[1])} is left out")
        return r and r[0]

    def emphasis(self, t: object, top: bool = True) -> str | None:
        t = reassociate(t)
        if isinstance(t, Num):
            return None if top and t.value == 0 else _num(t)
        if isinstance(t, Comp) and t.op and t.functor in ("+", "-", "*", "/"):
            parts = [self.emphasis(a, False) for a in t.args]
            if None in parts:
                return None
            text = f"-{parts[0]}" if len(parts) == 1 else f" {t.functor} ".join(parts)  # type: ignore[arg-type]
            return text if top else f"({text})"
        if isinstance(t, Atom) or (isinstance(t, Comp) and (t.functor == "." or not t.op)):
            r = self.ref(t)
            return r and r[0]
        self.warn(f"emphasis {to_text(t)} has no counterpart (an emphasis is a number, a "
                  "reference like Box.priority, or arithmetic on them): left out")
        return None

    def block(self, d: _Def) -> str:
        """One SEED schema as one htnexec schema, under its SEED text and its warnings."""
        self.vmap, self.line, mark = d.vmap, d.line, len(self.warnings)
        self.warn(_special(d.head))
        hard = isinstance(d.subs, Comp)
        entries: list[tuple[str, tuple, str | None]] = []
        goal: tuple | None = TRUE
        subs = d.subs.args[0].items if hard else d.subs.items  # type: ignore[union-attr]
        for i, e in enumerate(subs):
            self.line = e.line
            sub, emph, rel = e.items
            gate = self.cond(_items(rel)) or TRUE
            if hard and i and goal is None:
                self.warn(f"step {i} of the hard sequence $[...] has no goal: the sequence stops "
                          "there (the next step's precondition is false)")
            goal = self.expand(sub, _and(gate, goal or FALSE) if hard and i else gate,
                               self.emphasis(emph), entries, hard and i < len(subs) - 1)
        self.line = d.line
        lits = [] if d.goal is None else _items(d.goal)
        post = self.cond(lits) if lits else None
        if not lits:
            self.warn(f"{to_text(d.head)} is not teleological (no goal): no counterpart, its "
                      "postcondition is false, so it never ends by itself")
        if d.regs is not None and _items(d.regs):
            self.warn(f"regulations {to_text(d.regs)} have no counterpart: left out")
        head = _calltext(d.name, [d.vmap[p] for p in d.params])
        rows = ",\n".join(f"    ({c}, {_fmt(g)}" + (f", {em})" if em else ")")
                          for c, g, em in entries)
        body = f"<\n{rows}\n>" if entries else "<>"
        notes = [f"% warning (line {w.line}): {w.message}" for w in self.warnings[mark:]]
        return "\n".join([*d.above, f"% SEED schema {to_text(d.head)} (line {d.line}):",
                          *(f"%   {t}".rstrip() for t in d.text), *notes,
                          f"schema({head}, {body}, {_fmt(post or FALSE)})."])

    def define(self, term: Comp, text: list[str], above: list[str]) -> _Def | None:
        head, subs, *rest = term.args
        self.line = term.line
        lst = subs.args[0] if isinstance(subs, Comp) and subs.functor == "$" else subs
        if not isinstance(lst, PList) or lst.tail is not None:
            raise SeedFormatError(self.file, term.line, 0, f"the subtasks of schema "
                                  f"{to_text(head)[:60]} must be a list [[Behaviour, Emphasis, "
                                  f"Releaser], ...], not {to_text(subs)[:60]}")
        for e in lst.items:
            if not (isinstance(e, PList) and len(e.items) == 3 and e.tail is None):
                raise SeedFormatError(self.file, getattr(e, "line", term.line), 0, "a subtask "
                                      f"of schema {to_text(head)[:60]} must be [Behaviour, "
                                      f"Emphasis, Releaser], not {to_text(e)[:60]}")
        if isinstance(head, PVar | Num):
            self.warn(f"a schema named by {to_text(head)} cannot be called by name: left out")
            return None
        return _Def(head, subs, *[*rest, None, None][:2], term.line, text, above)

    def run(self) -> Translation:
        src, ops = self.src, Ops()
        clauses = list(split(src))
        spans = [(c[0].off, c[-1].end) for c in clauses]
        starts = [s for s, _ in spans]
        ends = {i: e for i, (_, e) in enumerate(spans)}
        groups: list[list[tuple[int, int]]] = []
        for s, e in src.comments:  # inside a clause or after it on its last line: its text
            k = bisect.bisect_right(starts, s) - 1
            if k >= 0 and (s < spans[k][1] or src.line(s) == src.line(spans[k][1] - 1)):
                ends[k] = max(ends[k], e)
            elif groups and src.line(s) <= src.line(groups[-1][-1][1]) + 1:
                groups[-1].append((s, e))
            else:
                groups.append([(s, e)])
        above: dict[int, list[str]] = {}
        items: list[tuple[int, object]] = []
        for g in groups:
            lines = [ln.rstrip() if ln.startswith("%") else f"% {ln}".rstrip()
                     for s, e in g for ln in src.text[s:e].expandtabs(4).split("\n")]
            k = bisect.bisect_left(starts, g[-1][1])
            if k < len(clauses) and src.line(starts[k]) <= src.line(g[-1][1]) + 1:
                above[k] = lines
            else:
                items.append((g[0][0], "\n".join(lines)))
        others: dict[str, list[int]] = {}
        for k, toks in enumerate(clauses):
            t0, self.line = toks[0], src.line(toks[0].off)
            text = src.text[starts[k]:ends[k]].expandtabs(4).split("\n")
            depth, rule = 0, False
            for t in toks:
                depth += (t.text in "([{") - (t.text in ")]}") if t.kind == "punct" else 0
                rule = rule or (depth == 0 and t.kind == "atom" and t.text in (":-", "-->"))
            if t0.kind == "atom" and t0.text in (":-", "?-") and not t0.functional:
                try:
                    body = Reader(src, toks, ops).clause().args[0]  # type: ignore[union-attr]
                except SeedFormatError:
                    body = None
                if not ops.declare(body) and not (isinstance(body, Comp) and body.functor in (
                        "dynamic", "discontiguous", "multifile")):
                    self.warn(f"directive {' '.join(text)[:60]} has no counterpart: left out")
                continue
            name = sig(toks)
            if name.startswith("schema/") and rule:
                self.warn("a schema computed by a Prolog rule (schema(...) :- ...) has no "
                          "counterpart: left out, its text kept as a comment")
                items.append((starts[k], "\n".join(["% left out (a Prolog rule):",
                                                    *(f"%   {t}".rstrip() for t in text)])))
            elif name in ("schema/2", "schema/3", "schema/4"):
                term = Reader(src, toks, ops).clause()
                if not (isinstance(term, Comp) and term.functor == "schema"):
                    raise src.fail(t0.off, "this is not a schema(...) fact: what follows it?")
                fn = key(term.args[0])
                if isinstance(fn, tuple) and fn[0] in SEQUENCES:
                    items.append((starts[k], "\n".join([
                        f"% SEED's built-in {fn[0]}/{fn[1]} (line {self.line}) is not "
                        "translated: its uses become explicit sequences",
                        *(f"%   {t}".rstrip() for t in text)])))
                elif (d := self.define(term, text, above.get(k, []))) is not None:
                    self.defs.append(d)
                    items.append((starts[k], d))
            elif name.split("/")[0] not in QUIET:
                others.setdefault(name, []).append(self.line)
        for name, lines in others.items():
            self.line = lines[0]
            self.warn(f"Prolog predicate {name} ({len(lines)} clause(s)) is not a schema: no "
                      "counterpart, left out")
        if not self.defs:
            what = (f"its first clause, {sig(clauses[0])}, is at line {src.line(starts[0])}"
                    if clauses else "the file has no clauses")
            raise SeedFormatError(self.file, 1, 0, "no schema(Name, Subtasks, Goal[, "
                                  f"Regulations]) fact: not a SEED long-term memory ({what})")
        for i, d in enumerate(self.defs):
            self.name(d)
            self.index.setdefault(key(d.head), []).append(i)
        out = [f"% Translated from the SEED long-term memory {Path(self.file).name} by "
               "htnexec import-seed;", "% the mapping, and what has no counterpart: docs/seed.md.",
               *(f"% warning (line {w.line}): {w.message}"
                 for w in sorted(self.warnings, key=lambda w: w.line)), ""]
        for _, item in sorted(items, key=lambda x: x[0]):
            out += [self.block(item) if isinstance(item, _Def) else str(item), ""]
        if self.stubs:
            out += ["% ---- behaviours called but not defined in the SEED file: concrete "
                    "primitives for a backend", ""]
        for name, n, line, text in self.stubs.values():
            out += [f"% called as {text} (line {line})",
                    f"schema({_calltext(name, [f'Arg{i}' for i in range(1, n + 1)])}, <>, false).",
                    ""]
        self.warnings.sort(key=lambda w: w.line)
        return Translation("\n".join(out).rstrip("\n") + "\n", self.warnings,
                           len(self.defs) + len(self.stubs))


def _decode(data: bytes | str, file: str) -> str:
    if isinstance(data, bytes):
        if (i := data.find(b"\0")) >= 0:
            raise SeedFormatError(file, data.count(b"\n", 0, i) + 1, 0,
                                  "a binary file (a NUL byte), not a SEED long-term memory")
        try:
            data = data.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            raise SeedFormatError(file, data.count(b"\n", 0, e.start) + 1, 0,
                                  f"not UTF-8 text (byte 0x{data[e.start]:02x}): a binary file?"
                                  ) from None
    return data.replace("\r\n", "\n").replace("\r", "\n")


def translate(data: bytes | str, file: str = "<string>") -> Translation:
    """The schema-language text for a SEED file; raises :class:`SeedFormatError`."""
    return _Translator(Source(_decode(data, file), file)).run()


def run_import(path: str, out: str | None, stderr: TextIO | None = None) -> int:
    """``htnexec import-seed``: 0 clean, 1 with warnings, 2 for input that is not SEED's."""
    from .errors import SchemaError
    from .repository import Repository

    err = stderr or sys.stderr
    try:
        p = Path(path)
        if not p.is_file():
            why = ("a folder" if p.is_dir() else "not a regular file" if p.exists()
                   else "no such file")
            raise SeedFormatError(path, 0, 0, f"cannot read it ({why})")
        if os.path.getsize(p) > MAX_BYTES:
            raise SeedFormatError(path, 0, 0, f"larger than {MAX_BYTES >> 20} MB: not a SEED file")
        tr = translate(p.read_bytes(), path)
    except OSError as e:
        print(f"htnexec: error: {path}: cannot read it ({e.strerror})", file=err)
        return 2
    except SeedFormatError as e:
        print(f"htnexec: error: {e}", file=err)
        return 2
    for w in tr.warnings:
        print(f"{path}:{w.line}: warning: {w.message}", file=err)
    if not out:
        sys.stdout.write(tr.text)
    elif Path(out).resolve() == p.resolve():
        print(f"htnexec: error: {out}: that is the SEED file itself; write elsewhere", file=err)
        return 2
    else:
        try:
            Path(out).write_text(tr.text, encoding="utf-8")
        except OSError as e:
            print(f"htnexec: error: {out}: cannot write it ({e.strerror})", file=err)
            return 2
    try:
        Repository.from_text(tr.text, out or "<output>")
    except SchemaError as e:
        first = e.diagnostics[0].format(caret=False).splitlines()[0]
        print(f"htnexec: error: the translation does not pass htnexec check: {first}", file=err)
        return 1
    print(f"{path}: {tr.schemata} schemata, {len(tr.warnings)} warning(s)"
          + (f", written to {out}" if out else ""), file=err)
    return 1 if tr.warnings else 0
