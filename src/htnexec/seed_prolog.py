"""The Prolog that SEED long-term memory files are written in, read for ``import-seed``.

A tokenizer (atoms, variables, numbers, quoted atoms and strings, ``%`` and ``/* */``
comments, the end-of-clause ``.``), a split into clauses that checks the brackets
balance, an operator-precedence reader of terms (the standard operators, SEED's
``\\ . - $``, and any ``:- op(...)`` a file declares), and unification. Every problem
is a :class:`SeedFormatError` with the file, line and column; none is a traceback.
"""

from __future__ import annotations

import bisect
import json
import math
import re
from dataclasses import dataclass, field

from .errors import HtnError

__all__ = ["Atom", "Comp", "Num", "Ops", "PList", "PVar", "Reader", "SeedFormatError",
           "Source", "Str", "Term", "has_vars", "key", "reassociate", "rename", "sig", "split",
           "subst", "to_text", "unify"]

MAX_DEPTH = 200
NAME = re.compile(r"[a-z][A-Za-z0-9_]*\Z")


class SeedFormatError(HtnError):
    """The input is not a SEED long-term memory that can be read: where, and why."""

    def __init__(self, file: str, line: int, column: int, message: str) -> None:
        self.file, self.line, self.column, self.message = file, line, column, message
        where = f"{file}:{line}:{column}" if column else f"{file}:{line}" if line else file
        super().__init__(f"{where}: {message}")


# ---------------------------------------------------------------- Prolog terms


@dataclass(frozen=True, slots=True)
class Atom:
    name: str
    line: int = field(default=0, compare=False)


@dataclass(frozen=True, slots=True)
class PVar:
    name: str
    line: int = field(default=0, compare=False)
    anon: bool = field(default=False, compare=False)


@dataclass(frozen=True, slots=True)
class Num:
    value: int | float
    text: str = field(compare=False)
    line: int = field(default=0, compare=False)


@dataclass(frozen=True, slots=True)
class Str:
    value: str
    line: int = field(default=0, compare=False)


@dataclass(frozen=True, slots=True)
class Comp:
    functor: str
    args: tuple
    op: bool = field(default=False, compare=False)
    line: int = field(default=0, compare=False)


@dataclass(frozen=True, slots=True)
class PList:
    items: tuple
    tail: object = None
    line: int = field(default=0, compare=False)


Term = Atom | PVar | Num | Str | Comp | PList
_PAIR = {"(": ")", "[": "]", "{": "}"}
_ESC = {"n": "\n", "t": "\t", "r": "\r", "a": "\a", "b": "\b", "f": "\f", "v": "\v",
        "0": "\0", "e": "\x1b", "s": " ", "\\": "\\", "'": "'", '"': '"', "`": "`"}
_LEX = re.compile(r"""(?P<ws>\s+)|(?P<com>%[^\n]*)|(?P<bcom>/\*)
 |(?P<num>0'(?:\\.|''|[^\\\n])|0x[0-9a-fA-F]+|0o[0-7]+|0b[01]+|\d+(?:\.\d+)?(?:[eE][+-]?\d+)?)
 |(?P<name>[^\W\d]\w*)|(?P<sym>[-+*/\\^<>=~:.?@\#&$]+)|(?P<punct>[()\[\]{},|!;])|(?P<q>['"`])""",
                  re.X)


@dataclass(slots=True)
class _Tok:
    kind: str  # atom var num str punct end
    text: str
    value: object
    off: int
    end: int
    functional: bool = False


class Source:
    """The decoded text, its tokens, its comments, and positions as lines."""

    def __init__(self, text: str, file: str) -> None:
        self.text, self.file = text, file
        self.starts = [0] + [m.end() for m in re.finditer("\n", text)]
        self.tokens: list[_Tok] = []
        self.comments: list[tuple[int, int]] = []
        self._lex()

    def line(self, off: int) -> int:
        return bisect.bisect_right(self.starts, off)

    def fail(self, off: int, message: str) -> SeedFormatError:
        line = self.line(off)
        return SeedFormatError(self.file, line, off - self.starts[line - 1] + 1, message)

    def _lex(self) -> None:
        text, i, n, toks = self.text, 0, len(self.text), self.tokens
        while i < n:
            m = _LEX.match(text, i)
            if m is None:
                raise self.fail(i, f"unexpected character {text[i]!r} (U+{ord(text[i]):04X})")
            kind, s, e = m.lastgroup, m.start(), m.end()
            if kind == "ws":
                pass
            elif kind == "com":
                self.comments.append((s, e))
            elif kind == "bcom":
                e = text.find("*/", s + 2)
                if e < 0:
                    raise self.fail(s, "this '/*' comment is never closed (truncated file?)")
                e += 2
                self.comments.append((s, e))
            elif kind == "q":
                e, value = self._quoted(s)
                toks.append(_Tok("atom" if text[s] == "'" else "str", text[s:e], value, s, e))
            elif kind == "num":
                value = _number(m.group())
                if isinstance(value, float) and not math.isfinite(value):
                    raise self.fail(s, f"number {m.group()} is too large")
                toks.append(_Tok("num", m.group(), value, s, e))
            elif kind == "name":
                word = m.group()
                toks.append(_Tok("var" if word[0] == "_" or word[0].isupper() else "atom",
                                 word, word, s, e))
            elif kind == "sym" and m.group() == "." and (e == n or text[e] in " \t\n\r\f\v%"):
                toks.append(_Tok("end", ".", ".", s, e))
            else:
                toks.append(_Tok("atom" if kind == "sym" else "punct", m.group(), m.group(), s, e))
            if toks and toks[-1].end == e and e < n and text[e] == "(":
                toks[-1].functional = toks[-1].kind == "atom"
            i = e

    def _quoted(self, s: int) -> tuple[int, str]:
        text, q, j, out = self.text, self.text[s], s + 1, []
        what = {"'": "quoted atom", '"': "string", "`": "string"}[q]
        while True:
            if j >= len(text) or text[j] == "\n":
                raise self.fail(s, f"this {what} is not closed on its line (truncated file?)")
            c = text[j]
            if c == q and text.startswith(q, j + 1):
                out.append(q)
                j += 2
            elif c == q:
                return j + 1, "".join(out)
            elif c == "\\" and j + 1 < len(text):
                e = text[j + 1]
                if e == "x" and (m := re.match(r"x([0-9a-fA-F]+)\\?", text[j + 1:])):
                    out.append(chr(min(int(m.group(1), 16), 0x10FFFF)))
                    j += 1 + m.end()
                    continue
                out.append("" if e == "\n" else _ESC.get(e, e))
                j += 2
            else:
                out.append(c)
                j += 1


def _number(text: str) -> int | float:
    if text.startswith("0'"):
        body = text[2:]
        return ord(_ESC.get(body[1], body[1]) if body.startswith("\\") else body[0])
    if text[:2] in ("0x", "0o", "0b"):
        return int(text, 0)
    if re.fullmatch(r"\d+", text):
        return int(text)
    return float(text)


class Ops:
    def __init__(self) -> None:
        self.infix: dict[str, tuple[int, str]] = {":-": (1200, "xfx"), "-->": (1200, "xfx"),
                                                  ";": (1100, "xfy"), "|": (1100, "xfy"),
                                                  "->": (1050, "xfy"), ",": (1000, "xfy")}
        for names, p, t in [("= \\= == \\== @< @> @=< @>= =.. is =:= =\\= < > =< >= != <=",
                             700, "xfx"), (": ^", 200, "xfy"), ("**", 200, "xfx"),
                            ("+ - /\\ \\/ xor", 500, "yfx"), (". *.*", 500, "xfy"),
                            ("* / // rem mod div << >>", 400, "yfx"), ("\\", 550, "xfy")]:
            self.infix.update((nm, (p, t)) for nm in names.split())
        self.prefix = {":-": (1200, "fx"), "?-": (1200, "fx"), "\\+": (900, "fy"),
                       "-": (600, "fx"), "+": (200, "fy"), "$": (500, "fx"),
                       **dict.fromkeys(["dynamic", "discontiguous", "initialization",
                                        "multifile", "module_transparent", "table"],
                                       (1150, "fx"))}

    def declare(self, t: Term) -> bool:
        """Apply ``op(P, Type, Names)``; False when ``t`` is not one."""
        if not (isinstance(t, Comp) and t.functor == "op" and len(t.args) == 3):
            return False
        p, typ, names = t.args
        if not (isinstance(p, Num) and isinstance(typ, Atom)):
            return False
        table = self.infix if typ.name in ("xfx", "xfy", "yfx") else (
            self.prefix if typ.name in ("fx", "fy") else None)
        for a in (names.items if isinstance(names, PList) else (names,)):
            if table is not None and isinstance(a, Atom):
                if p.value == 0:
                    table.pop(a.name, None)
                else:
                    table[a.name] = (int(p.value), typ.name)
        return True


class Reader:
    """Operator-precedence reader for one clause (its tokens end with the '.' token)."""

    def __init__(self, src: Source, toks: list[_Tok], ops: Ops) -> None:
        self.src, self.toks, self.ops, self.i = src, toks, ops, 0

    def clause(self) -> Term:
        t, _ = self.term(1200, 0)
        tok = self.toks[self.i]
        if tok.kind != "end":
            raise self.src.fail(tok.off, f"unexpected {tok.text!r}: an operator or ',' missing?")
        return t

    def _line(self, tok: _Tok) -> int:
        return self.src.line(tok.off)

    def _starts_term(self, tok: _Tok) -> bool:
        if tok.kind in ("num", "var", "str") or (tok.kind == "punct" and tok.text in "([{"):
            return True
        return tok.kind == "atom" and (tok.functional or tok.text not in self.ops.infix
                                       or tok.text in self.ops.prefix)

    def term(self, maxp: int, depth: int) -> tuple[Term, int]:
        if depth > MAX_DEPTH:
            raise self.src.fail(self.toks[self.i].off,
                                f"nested too deeply (more than {MAX_DEPTH} levels)")
        left, lp = self.primary(maxp, depth)
        while True:
            tok = self.toks[self.i]
            if tok.kind not in ("atom", "punct") or tok.text not in self.ops.infix:
                return left, lp
            p, typ = self.ops.infix[tok.text]
            if p > maxp or lp > (p - 1 if typ[0] == "x" else p):
                return left, lp
            depth += 1  # a long chain of operators makes a deep term too
            if depth > MAX_DEPTH:
                raise self.src.fail(tok.off, f"nested too deeply (more than {MAX_DEPTH} levels)")
            self.i += 1
            right, _ = self.term(p - 1 if typ[2] == "x" else p, depth + 1)
            left, lp = Comp(tok.text, (left, right), True, self._line(tok)), p

    def _expect(self, text: str, opener: _Tok) -> None:
        tok = self.toks[self.i]
        if tok.text != text or tok.kind != "punct":
            raise self.src.fail(tok.off, f"unexpected {tok.text!r}; expected {text!r} to close "
                                f"the {opener.text!r} at line {self._line(opener)}")
        self.i += 1

    def _args(self, opener: _Tok, close: str, depth: int) -> list[Term]:
        items = [self.term(999, depth + 1)[0]]
        while self.toks[self.i].text == "," and self.toks[self.i].kind == "punct":
            self.i += 1
            items.append(self.term(999, depth + 1)[0])
        if close:
            self._expect(close, opener)
        return items

    def primary(self, maxp: int, depth: int) -> tuple[Term, int]:
        tok = self.toks[self.i]
        self.i += 1
        line, k = self._line(tok), tok.kind
        if k == "num":
            return Num(tok.value, tok.text, line), 0  # type: ignore[arg-type]
        if k == "var":
            anon = tok.text == "_"
            return PVar(f"_{tok.off}" if anon else tok.text, line, anon), 0
        if k == "str":
            return Str(str(tok.value), line), 0
        if k == "punct" and tok.text == "(":
            t, _ = self.term(1200, depth + 1)
            self._expect(")", tok)
            return t, 0
        if k == "punct" and tok.text == "[":
            if self.toks[self.i].text == "]":
                self.i += 1
                return PList((), None, line), 0
            items, tail = self._args(tok, "", depth), None
            if self.toks[self.i].text == "|":
                self.i += 1
                tail = self.term(999, depth + 1)[0]
            self._expect("]", tok)
            return PList(tuple(items), tail, line), 0
        if k == "punct" and tok.text == "{":
            t, _ = self.term(1200, depth + 1)
            self._expect("}", tok)
            return Comp("{}", (t,), False, line), 0
        if k == "punct" and tok.text in "!;":
            return Atom(tok.text, line), 0
        if k == "atom":
            nxt = self.toks[self.i]
            if tok.functional:
                self.i += 1
                return Comp(tok.text, tuple(self._args(nxt, ")", depth)), False, line), 0
            if tok.text == "-" and nxt.kind == "num" and nxt.off == tok.end:
                self.i += 1
                return Num(-nxt.value, "-" + nxt.text, line), 0  # type: ignore[operator]
            if tok.text in self.ops.prefix and self._starts_term(nxt):
                p, typ = self.ops.prefix[tok.text]
                p = min(p, maxp)
                arg, _ = self.term(p - 1 if typ == "fx" else p, depth + 1)
                return Comp(tok.text, (arg,), True, line), p
            return Atom(str(tok.value), line), 0
        what = "end of the clause" if k == "end" else repr(tok.text)
        raise self.src.fail(tok.off, f"unexpected {what}; expected a term")


def to_text(t: object) -> str:
    """A term as Prolog-like text (for messages and string arguments)."""
    if isinstance(t, Atom):
        return t.name if NAME.match(t.name) or re.fullmatch(r"[-+*/\\^<>=~:.?@#&$]+|\[\]|!|;",
                                                            t.name) else repr(t.name)
    if isinstance(t, PVar):
        return "_" if t.anon else t.name.split("@")[0]
    if isinstance(t, Num):
        return t.text
    if isinstance(t, Str):
        return json.dumps(t.value)
    if isinstance(t, PList):
        tail = f"|{to_text(t.tail)}" if t.tail is not None else ""
        return "[" + ", ".join(map(to_text, t.items)) + tail + "]"
    if isinstance(t, Comp) and t.op and len(t.args) == 2:
        sep = t.functor if t.functor in (".", "\\", "/", "*.*", ":", "^") else (
            ", " if t.functor == "," else f" {t.functor} ")
        return sep.join(f"({to_text(a)})" if isinstance(a, Comp) and a.op and a.functor != t.functor
                        else to_text(a) for a in t.args)
    if isinstance(t, Comp) and t.op:
        return t.functor + to_text(t.args[0])
    assert isinstance(t, Comp)
    return f"{to_text(Atom(t.functor))}({', '.join(map(to_text, t.args))})"


def has_vars(t: object) -> bool:
    if isinstance(t, PVar):
        return True
    if isinstance(t, Comp):
        return any(map(has_vars, t.args))
    return isinstance(t, PList) and (any(map(has_vars, t.items)) or has_vars(t.tail))


def rename(t: object, tag: str) -> object:
    if isinstance(t, PVar):
        return PVar(t.name + tag, t.line, t.anon)
    if isinstance(t, Comp):
        return Comp(t.functor, tuple(rename(a, tag) for a in t.args), t.op, t.line)
    if isinstance(t, PList):
        return PList(tuple(rename(a, tag) for a in t.items),
                     None if t.tail is None else rename(t.tail, tag), t.line)
    return t


def walk(t: object, s: dict[str, object]) -> object:
    while isinstance(t, PVar) and t.name in s:
        t = s[t.name]
    return t


def subst(t: object, s: dict[str, object]) -> object:
    t = walk(t, s)
    if isinstance(t, Comp):
        return Comp(t.functor, tuple(subst(a, s) for a in t.args), t.op, t.line)
    if isinstance(t, PList):
        return PList(tuple(subst(a, s) for a in t.items),
                     None if t.tail is None else subst(t.tail, s), t.line)
    return t


def unify(a: object, b: object, s: dict[str, object]) -> bool:
    """Prolog unification; a callee's variables (renamed with '@') are bound first."""
    a, b = walk(a, s), walk(b, s)
    if isinstance(a, PVar) and isinstance(b, PVar) and a.name == b.name:
        return True
    for x, y in ((a, b), (b, a)):
        if isinstance(x, PVar) and "@" in x.name:
            s[x.name] = y
            return True
    for x, y in ((a, b), (b, a)):
        if isinstance(x, PVar):
            s[x.name] = y
            return True
    if isinstance(a, Num) and isinstance(b, Num):
        return type(a.value) is type(b.value) and a.value == b.value
    if isinstance(a, Comp) and isinstance(b, Comp):
        return (a.functor == b.functor and len(a.args) == len(b.args)
                and all(unify(x, y, s) for x, y in zip(a.args, b.args, strict=True)))
    if isinstance(a, PList) and isinstance(b, PList):
        n = min(len(a.items), len(b.items))
        if n == 0:
            return not a.items and not b.items
        if not all(unify(x, y, s) for x, y in zip(a.items[:n], b.items[:n], strict=True)):
            return False
        rest_a = PList(a.items[n:], a.tail) if len(a.items) > n else a.tail or PList(())
        rest_b = PList(b.items[n:], b.tail) if len(b.items) > n else b.tail or PList(())
        return unify(rest_a, rest_b, s)
    return a == b


def reassociate(t: object) -> object:
    """SEED's '.' (500, xfy) reads ``Box.priority + 1`` as ``Box.(priority + 1)``: undo it."""
    if isinstance(t, Comp) and t.op and t.functor == "." and len(t.args) == 2:
        r = t.args[1]
        if isinstance(r, Comp) and r.op and r.functor in ("+", "-", "*", "/") and len(r.args) == 2:
            left = reassociate(Comp(".", (t.args[0], r.args[0]), True, t.line))
            return Comp(r.functor, (left, reassociate(r.args[1])), True, t.line)
    if isinstance(t, Comp) and t.op and t.functor in ("+", "-", "*", "/"):
        return Comp(t.functor, tuple(map(reassociate, t.args)), True, t.line)
    return t


def key(t: object) -> object:
    """The principal functor, to skip clauses that cannot unify (None: a variable)."""
    if isinstance(t, Comp):
        return (t.functor, len(t.args))
    return None if isinstance(t, PVar) else ("[]",) if isinstance(t, PList) else t


def split(src: Source):  # type: ignore[no-untyped-def]
    """The clauses, each a list of tokens ending with its '.'; brackets must balance."""
    stack: list[_Tok] = []
    start = 0
    for i, tok in enumerate(src.tokens):
        if tok.kind == "punct" and tok.text in _PAIR:
            stack.append(tok)
        elif tok.kind == "punct" and tok.text in ")]}":
            if not stack:
                raise src.fail(tok.off, f"{tok.text!r} closes nothing (unbalanced brackets)")
            o = stack.pop()
            if _PAIR[o.text] != tok.text:
                raise src.fail(tok.off, f"{tok.text!r} does not close the {o.text!r} opened at "
                               f"line {src.line(o.off)} (unbalanced brackets)")
        elif tok.kind == "end":
            if stack:
                raise src.fail(stack[-1].off, f"this {stack[-1].text!r} is not closed before the "
                               f"'.' that ends the clause at line {src.line(tok.off)} "
                               "(unbalanced brackets)")
            yield src.tokens[start:i + 1]
            start = i + 1
    if stack:
        raise src.fail(stack[-1].off, f"this {stack[-1].text!r} is never closed: the file ends "
                       "first (truncated, or unbalanced brackets)")
    if start < len(src.tokens):
        raise src.fail(src.tokens[start].off, "this clause has no final '.': the file ends "
                       "first (truncated?)")


def sig(toks: list[_Tok]) -> str:
    t0, depth, n = toks[0], 0, 1
    if not t0.functional:
        return f"{t0.text}/0"
    for t in toks[1:]:
        if t.kind == "punct" and t.text in _PAIR:
            depth += 1
        elif t.kind == "punct" and t.text in ")]}":
            depth -= 1
            if depth == 0:
                break
        elif depth == 1 and t.kind == "punct" and t.text == ",":
            n += 1
    return f"{t0.text}/{n}"


