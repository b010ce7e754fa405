"""One way to read JSON handed to us by a person or another program.

Every JSON input (worlds, event logs, pallets, manifests, cell files, database rows)
goes through :func:`parse_json` or :func:`read_json`, so odd input fails the same
way everywhere: one message saying what is wrong and where, never a traceback.
What it refuses and why:

- bytes that are not UTF-8 (UTF-16 and UTF-32 are named, so the fix is obvious);
  a UTF-8 byte-order mark is accepted;
- ``NaN``, ``Infinity`` and numbers that overflow a float (``1e400``): they are not
  JSON, and they poison every computation downstream;
- integers longer than Python converts (4,300 digits) and nesting deeper than the
  decoder recurses (about 1,000 levels);
- files larger than ``max_bytes`` (64 MiB unless told), and anything that is not a
  regular file (a folder, a FIFO, a device).
"""

from __future__ import annotations

import codecs
import json
import math
import os
import stat
import sys
from pathlib import Path
from typing import Any

from .errors import HtnError

__all__ = ["JsonInputError", "parse_json", "read_json"]

MAX_BYTES = 64 * 1024 * 1024

_BOMS = (
    (codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
    (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"),
)


class JsonInputError(HtnError, ValueError):
    """JSON input that cannot be used: ``problem`` says what, ``source`` where (a file).

    Shown as ``FILE:LINE:COL: problem`` when the fault has a place in the text, else
    ``FILE: problem``; :attr:`detail` is the same without the file name.
    """

    def __init__(self, problem: str, source: str | None = None,
                 line: int | None = None, column: int | None = None) -> None:
        self.problem = problem
        self.source = source
        self.line = line
        self.column = column
        where = source or ""
        if source and line is not None:
            where += f":{line}:{column}"
        super().__init__(f"{where}: {problem}" if where else self.detail)

    @property
    def detail(self) -> str:
        """The problem and its place in the text, without the file name."""
        if self.line is None:
            return self.problem
        return f"{self.problem} (line {self.line}, column {self.column})"


def _constant(name: str) -> Any:
    raise JsonInputError(f"{name} is not a JSON number")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise JsonInputError(f"the number {text[:40]} is too large for a float")
    return value


def parse_json(data: str | bytes, source: str | None = None) -> Any:
    """Decode JSON text; :class:`JsonInputError` says what is wrong, naming ``source``."""
    if isinstance(data, bytes):
        for bom, name in _BOMS:
            if data.startswith(bom):
                raise JsonInputError(f"the text is {name}; save it as UTF-8", source)
        if data.startswith(codecs.BOM_UTF8):
            data = data[len(codecs.BOM_UTF8):]
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise JsonInputError(
                f"not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})", source
            ) from None
    else:
        text = data.removeprefix("\ufeff")
    try:
        return json.loads(text, parse_constant=_constant, parse_float=_float)
    except JsonInputError as e:
        raise JsonInputError(e.problem, source) from None
    except json.JSONDecodeError as e:
        raise JsonInputError(f"not valid JSON: {e.msg}", source, e.lineno, e.colno) from None
    except RecursionError:
        raise JsonInputError("nested too deeply to read (arrays or objects inside each "
                             "other more than about 1,000 levels)", source) from None
    except MemoryError:
        raise JsonInputError("too large to decode in memory", source) from None
    except ValueError:  # integers beyond the conversion limit
        raise JsonInputError(
            f"an integer has more than {sys.get_int_max_str_digits():,} digits", source
        ) from None


def read_json(
    path: str | os.PathLike[str], max_bytes: int | None = MAX_BYTES, what: str = "file"
) -> Any:
    """The decoded JSON of a file, or :class:`JsonInputError` naming the file and the fault.

    ``what`` names the file in messages: "cannot read the world file (...)".
    """
    path = Path(path)
    try:
        st = path.stat()
    except OSError as e:
        raise JsonInputError(f"cannot read the {what} ({e.strerror or e})", str(path)) from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else (
            "a FIFO" if stat.S_ISFIFO(st.st_mode) else "not a regular file")
        raise JsonInputError(f"is {kind}; give a JSON {what}", str(path))
    if max_bytes is not None and st.st_size > max_bytes:
        raise JsonInputError(
            f"{st.st_size:,} bytes, more than the {max_bytes:,} a JSON input may have", str(path)
        )
    try:
        data = path.read_bytes()
    except OSError as e:
        raise JsonInputError(f"cannot read the {what} ({e.strerror or e})", str(path)) from None
    return parse_json(data, str(path))
