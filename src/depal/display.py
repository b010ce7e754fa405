"""Text for a person's terminal: what depal prints with rich, user strings kept literal.

Case ids, barcodes, product names, locations, file names and the messages that contain
them come from files a person wrote; rich would read ``[bold]`` or ``[/x]`` in them as
markup (styling them, or raising MarkupError) and ``:smile:`` as an emoji. Everything
depal shows goes through :func:`literal`, which builds a :class:`rich.text.Text`: rich
prints it as it is, styles only where depal asks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.text import Text

__all__ = ["literal"]


def literal(*parts: object) -> Text:
    """The parts one after another, each shown as text; a ``(value, style)`` pair is
    shown in that rich style (``"bold"``, ``"red"``, ``"dim"``), anything else plainly.

    >>> literal("box ", ("[/x]", "bold"), " stored").plain
    'box [/x] stored'
    """
    from rich.text import Text

    out = Text()
    for part in parts:
        if isinstance(part, Text):
            out.append_text(part)
        elif isinstance(part, tuple) and len(part) == 2:
            out.append(str(part[0]), style=str(part[1]) if part[1] else None)
        else:
            out.append(str(part))
    return out
