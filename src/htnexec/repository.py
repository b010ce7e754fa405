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

from .conditions import CompiledCondition
from .errors import (
    ConfigurationError,
    Diagnostic,
    SchemaError,
    SchemaSemanticError,
    SchemaSyntaxError,
    TaskError,
)
from .language import BoolLit, Call, Const, Schema, Span, Var, variables
from .parser import parse_call, parse_schemata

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


class Repository:
    """Schemata by (name, arity), loaded from ``.schema`` files and folders."""

    def __init__(self, schemata: Iterable[Schema] = (), sources: dict[str, str] | None = None):
        self.schemata: dict[tuple[str, int], Schema] = {}
        self.sources: dict[str, str] = dict(sources or {})
        self.diagnostics: list[Diagnostic] = []
        self._plans: dict[tuple[str, int], SchemaPlan] = {}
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
        return cls._from_sources(sources)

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
        repo = cls(schemata, sources)
        repo.syntax_failed = syntax_failed
        repo.diagnostics = diags + repo.check()
        return repo

    syntax_failed = False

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
        text = self.sources.get(span.file)
        line = None
        if text is not None and span.line:
            lines = text.splitlines()
            line = lines[span.line - 1] if span.line <= len(lines) else None
        return Diagnostic(sev, msg, span.file, span.line, span.column, line, hint)

    def check(self) -> list[Diagnostic]:
        """Every static error and warning of DESIGN.md §2, in file order."""
        out: list[Diagnostic] = []
        for first, again in self._duplicates:
            where = f"{first.span.file}:{first.span.line}"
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
            if not isinstance(a, Var):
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

        def unbound(node: object, what: str) -> None:
            for v in variables(node):  # type: ignore[arg-type]
                if v.name not in params:
                    out.append(self._diag(
                        "error",
                        f"variable {v.name} in {what} is not a parameter of {s.name}",
                        v.span,
                        f"add it to the head ({s.name}({', '.join([*params, v.name])})) "
                        "or use a constant",
                    ))

        for e in s.entries:
            sig = e.call.signature
            if sig not in self.schemata:
                arities = self._by_name.get(e.call.name)
                if arities:
                    want = " or ".join(str(n) for n in sorted(arities))
                    out.append(self._diag(
                        "error",
                        f"{e.call.name} takes {want} argument(s), "
                        f"but is called with {len(e.call.args)}",
                        e.call.span,
                    ))
                else:
                    out.append(self._diag(
                        "error",
                        f"subtask {e.call.name}/{len(e.call.args)} names no schema",
                        e.call.span,
                        _suggest(e.call.name, self._by_name),
                    ))
            unbound(e.call, f"subtask {e.call.name}")
            unbound(e.pre, f"the precondition of {e.call.name}")
        unbound(s.post, f"the postcondition of {s.name}")
        return out

    def _check_recursion(self) -> list[Diagnostic]:
        """Warn about cycles whose every edge is unconditionally true: nothing can stop them."""
        out: list[Diagnostic] = []
        graph: dict[tuple[str, int], list[tuple[tuple[str, int], Schema, int]]] = {}
        for sig, s in self.schemata.items():
            graph[sig] = [
                (e.call.signature, s, k)
                for k, e in enumerate(s.entries)
                if isinstance(e.pre, BoolLit) and e.pre.value and e.call.signature in self.schemata
            ]
        seen_cycles: set[frozenset[tuple[str, int]]] = set()
        for start in graph:
            stack = [(start, [start])]
            while stack:
                node, path = stack.pop()
                for nxt, s, k in graph[node]:
                    if nxt == start:
                        key = frozenset(path)
                        if key not in seen_cycles:
                            seen_cycles.add(key)
                            loop = " -> ".join(f"{n}/{a}" for n, a in [*path, start])
                            out.append(self._diag(
                                "warning",
                                f"recursion {loop} has no precondition that could stop it",
                                s.entries[k].call.span,
                                "guard the recursive subtask with a precondition",
                            ))
                    elif nxt not in path and len(path) < 64:
                        stack.append((nxt, [*path, nxt]))
        return out

    # ------------------------------------------------------------ grounding

    def lookup(self, name: str, arity: int) -> Schema:
        s = self.schemata.get((name, arity))
        if s is None:
            arities = self._by_name.get(name)
            if arities:
                want = " or ".join(str(n) for n in sorted(arities))
                raise TaskError(f"task {name} takes {want} argument(s), not {arity}")
            raise TaskError(
                f"no task named {name}/{arity} in the repository"
                + (f" ({_suggest(name, self._by_name)})" if self._by_name else " (it is empty)")
            )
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
            )
            self._plans[schema.signature] = plan
        return plan


def _show(t: object) -> str:
    from .language import format_term

    return format_term(t)  # type: ignore[arg-type]


def _suggest(name: str, known: dict[str, list[int]]) -> str | None:
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1)
    return f"did you mean {close[0]}?" if close else None


def _schema_files(p: Path) -> list[Path]:
    if p.is_dir():
        return sorted(f for f in p.rglob("*.schema") if f.is_file())
    if p.is_file():
        return [p]
    raise ConfigurationError(f"{p}: no such file or folder")
