"""Screen lines and frames for the live view, without rich's layout machinery.

A :class:`Line` is a list of (text, style) pieces with its width in cells; a
:class:`Frame` is a whole screen of them that renders straight to segments. At
10+ redraws a second rich's own ``Text`` and layout would be most of the cost.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from rich.cells import cell_len, set_cell_size
from rich.segment import ControlType

if TYPE_CHECKING:
    from rich.console import Console, ConsoleOptions
    from rich.segment import Segment
    from rich.style import Style

__all__ = ["Frame", "Line", "box", "clean"]


_CONTROL = {c: " " for c in range(32)} | {127: " "}


def clean(text: str) -> str:
    """Control characters (a newline in a reason, an escape in a value) become spaces."""
    return text.translate(_CONTROL) if not text.isprintable() else text


class Line:
    """One screen line as (text, style) pieces, with its width in cells.

    The view builds frames from these instead of rich ``Text``: a piece is two
    strings, a frame renders straight to segments, and nothing wraps, which keeps
    a 50-line frame to about a millisecond.
    """

    __slots__ = ("parts", "width")

    def __init__(self, text: str = "", style: str = "") -> None:
        self.parts: list[tuple[str, str]] = []
        self.width = 0
        if text:
            self.append(text, style)

    def append(self, text: str, style: str = "") -> Line:
        if text:
            parts = self.parts
            if parts and parts[-1][1] == style:  # fewer, longer segments render faster
                parts[-1] = (parts[-1][0] + text, style)
            else:
                parts.append((text, style))
            self.width += len(text) if text.isascii() else cell_len(text)
        return self

    def extend(self, other: Line) -> Line:
        self.parts.extend(other.parts)
        self.width += other.width
        return self

    def fit(self, width: int) -> Line:
        """Cut to ``width`` cells (an ellipsis marks the cut) or pad with spaces."""
        if self.width > width:
            keep: list[tuple[str, str]] = []
            used = 0
            for text, style in self.parts:
                w = cell_len(text)
                if used + w >= width:
                    room = width - used - 1
                    if room > 0:
                        keep.append((set_cell_size(text, room), style))
                    keep.append(("…", style or "dim"))
                    break
                keep.append((text, style))
                used += w
            self.parts = keep
            self.width = width
        elif self.width < width:
            self.parts.append((" " * (width - self.width), ""))
            self.width = width
        return self

    @property
    def plain(self) -> str:
        return "".join(t for t, _ in self.parts)

    def style_of(self, text: str) -> str | None:
        """The style of the first piece containing ``text`` (for tests)."""
        for t, s in self.parts:
            if text in t:
                return s
        return None

    def __repr__(self) -> str:
        return f"<Line {self.plain!r}>"


class Frame:
    """A whole view as lines; a rich renderable that yields its segments directly.

    With ``raw`` (the live display on a real terminal) each line goes out as one
    pre-coloured control segment: rich writes it as it is and only counts lines,
    which halves the cost of a redraw. Recording consoles get ordinary segments.
    """

    def __init__(self, lines: list[Line], raw: bool = False) -> None:
        self.lines = lines
        self.raw = raw

    @property
    def plain(self) -> str:
        return "\n".join(ln.plain.rstrip() for ln in self.lines)

    def find(self, text: str) -> Line | None:
        return next((ln for ln in self.lines if text in ln.plain), None)

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> Iterator[Segment]:
        from rich.segment import Segment
        from rich.style import Style

        newline = Segment.line()
        get = console.get_style
        if self.raw and not console.record:
            codes = _sgr_table(console)
            for ln in self.lines:
                out = []
                for text, style in ln.parts:
                    sgr = codes.get(style)
                    if sgr is None:
                        sgr = codes[style] = _sgr(console, get(style)) if style else ""
                    out.append(f"\x1b[{sgr}m{text}\x1b[0m" if sgr else text)
                # A control segment is written as it is and counts no width.
                yield Segment("".join(out), None, _RAW)
                yield newline
            return
        styles: dict[str, Style] = {"": Style.null()}
        for ln in self.lines:
            for text, style in ln.parts:
                st = styles.get(style)
                if st is None:
                    st = styles[style] = get(style)
                yield Segment(text, st)
            yield newline


_RAW: Any = ((ControlType.BELL,),)  # any non-empty control marks the text as raw; never sent
_SGR_TABLES: dict[tuple[int, str | None, bool], dict[str, str]] = {}


def _sgr_table(console: Console) -> dict[str, str]:
    key = (id(console), console.color_system, console.no_color)
    table = _SGR_TABLES.get(key)
    if table is None:
        if len(_SGR_TABLES) > 16:
            _SGR_TABLES.clear()
        table = _SGR_TABLES[key] = {}
    return table


def _sgr(console: Console, style: Style) -> str:
    """The SGR parameters of a style on this console ("" for none)."""
    from rich.color import ColorSystem

    system = console.color_system
    if console.no_color:
        style = style.without_color
    if system is None:
        style = style.without_color
        system = "standard"
    cs = {"standard": ColorSystem.STANDARD, "256": ColorSystem.EIGHT_BIT,
          "truecolor": ColorSystem.TRUECOLOR, "windows": ColorSystem.WINDOWS}[system]
    return style._make_ansi_codes(cs)


def box(title: str, lines: list[Line], width: int, height: int) -> list[Line]:
    """A rounded box ``width`` cells wide around at most ``height`` lines."""
    inner = max(1, width - 4)
    title = title[: max(0, width - 6)]
    top = Line("╭─ ", "dim").append(title, "bold").append(
        " " + "─" * max(0, width - 5 - cell_len(title)) + "╮", "dim")
    out = [top]
    for ln in lines[: max(1, height)] or [Line("—", "dim")]:
        out.append(Line("│ ", "dim").extend(ln.fit(inner)).append(" │", "dim"))
    out.append(Line("╰" + "─" * (width - 2) + "╯", "dim"))
    return out
