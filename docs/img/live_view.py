"""Draws docs/img/live_view.png: one frame of the live view in the middle of a run.

The frame is the widget's own (``LiveView.render``), drawn cell by cell in a
monospace font with matplotlib, so the picture is what a terminal shows.
Run from the repository root: ``.venv/bin/python docs/img/live_view.py``.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from rich.cells import cell_len
from rich.console import Console

from htnexec import Executive, Repository, SimClock
from htnexec.view import SPINNER, LiveView

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from tests.htnexec import slow_cell  # noqa: E402 - the test double of the cell

COLOURS = {"green": "#4fbf5a", "blue": "#5b8ff0", "red": "#e05252", "yellow": "#e0b030",
           "magenta": "#c070e0", "white": "#ffffff"}
WIDTH, HEIGHT = 150, 34

ex = Executive(Repository.load(ROOT / "tasks"), backends=[slow_cell.primitives],
               clock=SimClock())
ex.world.set("b2", "known", True)  # vision read b2's barcode; b1 goes to the reader
b1 = ex.allocate("store(b1)")
ex.allocate("store(b2)")
view = LiveView(ex, Console(file=io.StringIO()), watch="events")
ex.subscribe(view)
reader = b1.find("kr60_to_reader(b1)")
ex.run(until=lambda: getattr(reader.state, "value", None) == "running")
ex.run(max_ticks=2)
frame = view.render(WIDTH, HEIGHT)

cw, ch = 0.6, 1.25  # a monospace cell, in font-size units
fig = plt.figure(figsize=(WIDTH * cw * 0.11, len(frame.lines) * ch * 0.11), dpi=110)
ax = fig.add_axes((0, 0, 1, 1))
ax.set_xlim(0, WIDTH)
ax.set_ylim(len(frame.lines), 0)
ax.axis("off")
fig.patch.set_facecolor("#1e1e1e")
for row, line in enumerate(frame.lines):
    col = 0
    for text, style in line.parts:
        words = style.split()
        colour = next((COLOURS[w] for w in words if w in COLOURS), "#d0d0d0")
        if "reverse" in words:
            ax.add_patch(plt.Rectangle((col, row), cell_len(text), 1, color="#d0d0d0"))
            colour = "#1e1e1e"
        if "on" in words:  # "bold white on red": the failed state
            ax.add_patch(plt.Rectangle((col, row), cell_len(text), 1, color=COLOURS["red"]))
        for k, chr_ in enumerate(text):  # one glyph per cell: the grid stays exact
            if chr_ in SPINNER:
                chr_ = "*"  # the monospace font has no braille spinner
            if chr_ != " ":
                ax.text(col + k + 0.5, row + 0.78, chr_, family="DejaVu Sans Mono",
                        fontsize=8, color=colour, ha="center",
                        weight="bold" if "bold" in words else "normal",
                        style="italic" if "italic" in words else "normal",
                        alpha=0.6 if "dim" in words else 1.0)
        col += cell_len(text)
fig.savefig(ROOT / "docs" / "img" / "live_view.png", facecolor=fig.get_facecolor())
