"""The task repository: schemata loaded from files, indexed and checked.

It answers the two questions the executive asks while growing trees — which
schema does this call name, and what are its compiled conditions — and the one
``htnexec check`` asks: is this library of tasks sound?
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .conditions import CompiledCondition, CompiledEmphasis
from .errors import (
    ConfigurationError,
    Diagnostic,
    SchemaError,
    SchemaSemanticError,
    SchemaSyntaxError,
    TaskError,
)
from .language import And, Arith, BoolLit, Call, Compare, Const, Not, Or, Ref, Schema, Span, Var
from .parser import _no_gc, parse_call, parse_schemata

__all__ = ["Repository", "SchemaPlan"]


@dataclass(slots=True)
class SchemaPlan:
    """What a schema compiles to: the conditions and how each child's arguments bind.

    ``child_args[k][j]`` is an int (take the parent's j-th argument) or a
    ``Const`` (a constant written in the file).
    """

    schema: Schema
    post: CompiledCondition
    pres: list[CompiledCondition]
    child_args: list[tuple[int | Const, ...]]
    children: list[Schema | None] = field(default_factory=list)
    emphases: list[CompiledEmphasis | None] = field(default_factory=list)


class Repository:
    """Schemata by (name, arity), loaded from ``.schema`` files and folders."""

    def __init__(self, schemata: Iterable[Schema] = (), sources: dict[str, str] | None = None):
        self.schemata: dict[tuple[str, int], Schema] = {}
        self.sources: dict[str, str] = dict(sources or {})
        self.diagnostics: list[Diagnostic] = []
        self._plans: dict[tuple[str, int], SchemaPlan] = {}
        self._lines: dict[str, list[str]] = {}
        self._suggester: _Suggester | None = None
        self._all: list[Schema] = list(schemata)
        self._index()

    # ------------------------------------------------------------ loading

    @classmethod
    def load(cls, *paths: str | os.PathLike[str], strict: bool = False) -> Repository:
        """Load files and folders (``*.schema``, recursively); raise on any error."""
        repo = cls.collect(*paths)
        errors = [d for d in repo.diagnostics if d.severity == "error" or strict]
        if errors:
            raise (SchemaSyntaxError if repo.syntax_failed else SchemaSemanticError)(errors)
        return repo

    @classmethod
    def from_text(cls, text: str, file: str = "<string>") -> Repository:
        """A repository from one string of schemata; raises on errors."""
        repo = cls._from_sources({file: text})
        errors = [d for d in repo.diagnostics if d.severity == "error"]
        if errors:
            raise (SchemaSyntaxError if repo.syntax_failed else SchemaSemanticError)(errors)
        return repo

    @classmethod
    def collect(cls, *paths: str | os.PathLike[str]) -> Repository:
        """Load what can be loaded; every problem lands in ``diagnostics`` (for ``check``)."""
        sources: dict[str, str] = {}
        for p in paths:
            for f in _schema_files(Path(p)):
                try:
                    sources[str(f)] = f.read_text(encoding="utf-8")
                except UnicodeDecodeError as e:
                    raise ConfigurationError(f"{f}: not UTF-8 text ({e.reason})") from None
                except OSError as e:
                    raise ConfigurationError(f"{f}: cannot read it ({e.strerror})") from None
        repo = cls._from_sources(sources)
        repo.paths = tuple(str(p) for p in paths)
        return repo

    @classmethod
    def _from_sources(cls, sources: dict[str, str]) -> Repository:
        schemata: list[Schema] = []
        diags: list[Diagnostic] = []
        syntax_failed = False
        for file, text in sources.items():
            try:
                schemata.extend(parse_schemata(text, file))
            except SchemaError as e:
                diags.extend(e.diagnostics)
                syntax_failed = True
        with _no_gc():
            repo = cls(schemata, sources)
            repo.syntax_failed = syntax_failed
            repo.diagnostics = diags + repo.check()
        return repo

    syntax_failed = False
    paths: tuple[str, ...] = ()
    """The files and folders it was collected from (what :meth:`Executive.reload` re-reads)."""

    def _index(self) -> None:
        self._duplicates: list[tuple[Schema, Schema]] = []
        for s in self._all:
            first = self.schemata.get(s.signature)
            if first is not None:
                self._duplicates.append((first, s))
            else:
                self.schemata[s.signature] = s
        self._by_name: dict[str, list[int]] = {}
        for name, arity in self.schemata:
            self._by_name.setdefault(name, []).append(arity)

    def __len__(self) -> int:
        return len(self.schemata)

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter(self.schemata.values())

    def __contains__(self, signature: object) -> bool:
        return signature in self.schemata

    # ------------------------------------------------------------ checks

    def _diag(self, sev: str, msg: str, span: Span, hint: str | None = None) -> Diagnostic:
        line = None
        if span.line:
            lines = self._lines.get(span.file)
            if lines is None:
                text = self.sources.get(span.file)
                # Lines as the parser counts them: only "\n" ends one.
                lines = self._lines[span.file] = text.split("\n") if text is not None else []
            line = lines[span.line - 1] if span.line <= len(lines) else None
        return Diagnostic(sev, msg, span.file, span.line, span.column, line, hint)

    def check(self) -> list[Diagnostic]:
        """Every static error and warning of the language (docs/language.md), in file order."""
        out: list[Diagnostic] = []
        for first, again in self._duplicates:
            where = f"{first.span.file}:{first.span.line}:{first.span.column}"
            out.append(self._diag(
                "error",
                f"schema {again.name}/{len(again.head.args)} is defined twice (first at {where})",
                again.head.span,
                "give one of them another name, or merge their subtask lists",
            ))
        for s in self._all:
            out.extend(self._check_schema(s))
        out.extend(self._check_recursion())
        out.sort(key=lambda d: (d.file, d.line, d.column))
        return out

    def _check_schema(self, s: Schema) -> list[Diagnostic]:
        out: list[Diagnostic] = []
        params: dict[str, Var] = {}
        for a in s.head.args:
            if type(a) is not Var:
                out.append(self._diag(
                    "error",
                    f"parameter {_show(a)} of {s.name} is a constant; a head takes variables",
                    a.span, "write an upper-case name such as Box",
                ))
            elif a.name in params:
                out.append(self._diag(
                    "error", f"parameter {a.name} appears twice in the head of {s.name}", a.span
                ))
            else:
                params[a.name] = a
        schemata = self.schemata
        for e in s.entries:
            call = e.call
            # A file that did not parse may define it: say nothing rather than guess.
            if (call.name, len(call.args)) not in schemata and not self.syntax_failed:
                arities = self._by_name.get(call.name)
                if arities:
                    out.append(self._diag(
                        "error",
                        f"{call.name} takes {_arguments(arities)}, "
                        f"but is called with {len(call.args)}",
                        call.span,
                    ))
                else:
                    out.append(self._diag(
                        "error",
                        f"subtask {call.name}/{len(call.args)} names no schema",
                        call.span,
                        self._suggest(call.name),
                    ))
            parts: tuple[tuple[Any, str], ...] = ((call, "subtask"), (e.pre, "the precondition of"))
            if e.emphasis is not None:
                parts += ((e.emphasis, "the emphasis of"),)
            for node, what in parts:
                for v in _unbound(node, params):
                    out.append(self._unbound_diag(s, params, v, f"{what} {call.name}"))
        for v in _unbound(s.post, params):
            out.append(self._unbound_diag(s, params, v, f"the postcondition of {s.name}"))
        return out

    def _unbound_diag(self, s: Schema, params: dict[str, Var], v: Var, what: str) -> Diagnostic:
        return self._diag(
            "error",
            f"variable {v.name} in {what} is not a parameter of {s.name}",
            v.span,
            f"add it to the head ({s.name}({', '.join([*params, v.name])})) or use a constant",
        )

    def _suggest(self, name: str) -> str | None:
        """``did you mean take?`` for a misspelt task name, or None."""
        if self._suggester is None:
            self._suggester = _Suggester(list(self._by_name))
        close = self._suggester.closest(name)
        return f"did you mean {close}?" if close else None

    def _check_recursion(self) -> list[Diagnostic]:
        """Warn about cycles whose every edge is unconditionally true: nothing can stop them.

        Linear in the size of the repository: the strongly connected components of the
        graph of ``true``-guarded calls (Tarjan's algorithm, without recursion), one
        warning per component, showing its shortest cycle.
        """
        # Only schemata with an unconditional call can be on such a cycle; calls to
        # others are left out before the search (most schemata are concrete).
        graph: dict[tuple[str, int], list[tuple[tuple[str, int], int]]] = {}
        for sig, s in self.schemata.items():
            edges = [
                ((e.call.name, len(e.call.args)), k)
                for k, e in enumerate(s.entries)
                if type(e.pre) is BoolLit and e.pre.value
            ]
            if edges:
                graph[sig] = edges
        for sig, edges in graph.items():
            graph[sig] = [(n, k) for n, k in edges if n in graph]
        out: list[Diagnostic] = []
        for component in _strongly_connected(graph):
            first = component[0]
            members = set(component)
            if len(component) == 1 and all(n != first for n, _ in graph[first]):
                continue
            cycle, k = _shortest_cycle(first, graph, members)
            names = [f"{n}/{a}" for n, a in [*cycle, first]]
            if len(cycle) > 6:  # a long ring: its ends say enough
                names = [*names[:3], "...", *names[-3:]]
            loop = " -> ".join(names) + (f" ({len(cycle)} schemata)" if len(cycle) > 6 else "")
            closing = self.schemata[cycle[-1]]
            out.append(self._diag(
                "warning",
                f"recursion {loop} has no precondition that could stop it",
                closing.entries[k].call.span,
                "guard the recursive subtask with a precondition",
            ))
        return out

    # ------------------------------------------------------------ grounding

    def lookup(self, name: str, arity: int) -> Schema:
        s = self.schemata.get((name, arity))
        if s is None:
            arities = self._by_name.get(name)
            if arities:
                raise TaskError(f"task {name} takes {_arguments(arities)}, not {arity}")
            if not self._by_name:
                hint = "it is empty"
            else:
                hint = self._suggest(name) or "its tasks: " + ", ".join(
                    f"{n}/{a}" for n, a in list(self.schemata)[:8]
                ) + (", …" if len(self.schemata) > 8 else "")
            raise TaskError(f"no task named {name}/{arity} in the repository ({hint})")
        return s

    def resolve(self, task: str | Call) -> tuple[Schema, tuple[object, ...]]:
        """``"store(b1)"`` → (the store/1 schema, ("b1",))."""
        call = parse_call(task) if isinstance(task, str) else task
        schema = self.lookup(call.name, len(call.args))
        values = tuple(a.value for a in call.args if isinstance(a, Const))
        return schema, values

    def plan(self, schema: Schema) -> SchemaPlan:
        """The compiled form of a schema, built once and shared by every node."""
        plan = self._plans.get(schema.signature)
        if plan is None:
            params = schema.params
            index = {p: i for i, p in enumerate(params)}
            child_args: list[tuple[int | Const, ...]] = []
            for e in schema.entries:
                child_args.append(tuple(
                    index[a.name] if isinstance(a, Var) else a for a in e.call.args
                ))
            plan = SchemaPlan(
                schema,
                CompiledCondition(schema.post, params),
                [CompiledCondition(e.pre, params) for e in schema.entries],
                child_args,
                [self.schemata.get(e.call.signature) for e in schema.entries],
                [None if e.emphasis is None else CompiledEmphasis(e.emphasis, params)
                 for e in schema.entries],
            )
            self._plans[schema.signature] = plan
        return plan


def _arguments(arities: list[int]) -> str:
    """``[1]`` → "1 argument"; ``[0, 2]`` → "0 or 2 arguments"."""
    ns = sorted(arities)
    return " or ".join(str(n) for n in ns) + (" argument" if ns == [1] else " arguments")


def _show(t: object) -> str:
    from .language import format_term

    return format_term(t)  # type: ignore[arg-type]


_NONE: list[Var] = []  # shared, never changed


def _unbound(node: object, params: dict[str, Var]) -> list[Var]:
    """The variables a condition or call mentions that are not parameters, in text order."""
    t = type(node)
    if t is Ref:  # the common cases: a condition that is one reference, true, a call
        base = node.base  # type: ignore[attr-defined]
        return _NONE if type(base) is not Var or base.name in params else [base]
    if t is BoolLit:
        return _NONE
    if t is Call:
        return [
            a for a in node.args  # type: ignore[attr-defined]
            if type(a) is Var and a.name not in params
        ]
    out: list[Var] = []
    stack = [node]
    while stack:
        n = stack.pop()
        t = type(n)
        if t is Var:
            if n.name not in params:  # type: ignore[attr-defined]
                out.append(n)  # type: ignore[arg-type]
        elif t is Ref:
            stack.append(n.base)  # type: ignore[attr-defined]
        elif t is And or t is Or:
            stack.extend(reversed(n.items))  # type: ignore[attr-defined]
        elif t is Not:
            stack.append(n.operand)  # type: ignore[attr-defined]
        elif t is Compare or t is Arith:
            stack.extend((n.right, n.left))  # type: ignore[attr-defined]
        elif t is Call:
            stack.extend(reversed(n.args))  # type: ignore[attr-defined]
    return out


class _Suggester:
    """The closest known name to a misspelt one, fast even among 100,000 names.

    Small repositories ask :mod:`difflib` directly; large ones first narrow the
    candidates to names within one deletion of each other (covering one typo:
    a letter missing, extra, changed or, mostly, swapped), so that each question
    costs a few dictionary look-ups instead of a scan of every name.
    """

    SMALL = 2000

    def __init__(self, names: list[str]) -> None:
        self.names = names
        self.index: dict[str, list[str]] | None = None
        if len(names) > self.SMALL:
            self.index = {}
            for n in names:
                for key in _deletions(n):
                    self.index.setdefault(key, []).append(n)

    def closest(self, name: str) -> str | None:
        import difflib

        if self.index is None:
            close = difflib.get_close_matches(name, self.names, n=1)
            return close[0] if close else None
        found = {c for key in _deletions(name) for c in self.index.get(key, ())}
        found.discard(name)
        if not found:
            return None
        return max(sorted(found), key=lambda c: difflib.SequenceMatcher(None, name, c).ratio())


def _deletions(word: str) -> set[str]:
    return {word, *(word[:i] + word[i + 1:] for i in range(len(word)))}


def _schema_files(p: Path) -> list[Path]:
    if p.is_dir():
        return sorted(f for f in p.rglob("*.schema") if f.is_file())
    if p.is_file():
        return [p]
    if p.exists():
        raise ConfigurationError(
            f"{p}: not a regular file or folder (a FIFO, socket or device); give .schema files")
    raise ConfigurationError(f"{p}: no such file or folder")


Signature = tuple[str, int]


def _strongly_connected(
    graph: dict[Signature, list[tuple[Signature, int]]],
) -> list[list[Signature]]:
    """Tarjan's strongly connected components, iteratively; members in first-seen order."""
    index: dict[Signature, int] = {}
    low: dict[Signature, int] = {}
    on_stack: set[Signature] = set()
    stack: list[Signature] = []
    components: list[list[Signature]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for nxt, _ in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(graph[nxt])))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component: list[Signature] = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    component.sort(key=index.__getitem__)
                    components.append(component)
    components.sort(key=lambda c: index[c[0]])
    return components


def _shortest_cycle(
    start: Signature,
    graph: dict[Signature, list[tuple[Signature, int]]],
    members: set[Signature],
) -> tuple[list[Signature], int]:
    """The shortest cycle through ``start`` inside its component (breadth first).

    Returns the nodes from ``start`` on, and the entry index of the call that closes it.
    """
    parent: dict[Signature, Signature | None] = {start: None}
    queue = [start]
    for node in queue:  # the list grows while we walk it: a FIFO queue
        for nxt, k in graph[node]:
            if nxt == start:
                path = [node]
                while parent[path[-1]] is not None:
                    path.append(parent[path[-1]])  # type: ignore[arg-type]
                return path[::-1], k
            if nxt in members and nxt not in parent:
                parent[nxt] = node
                queue.append(nxt)
    raise AssertionError("a strongly connected component always has a cycle")
