"""Markdown: the tables of report.md, and the generated blocks of the pages in docs/."""

from pathlib import Path

import numpy as np
import pandas as pd


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub Markdown table; floats with 4 significant digits."""
    fmt = lambda v: f"{v:.4g}" if isinstance(v, (float, np.floating)) else str(v)  # noqa: E731
    head = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "---|" * len(frame.columns)
    body = ["| " + " | ".join(fmt(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *body])


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- begin generated: {name} -->", f"<!-- end generated: {name} -->"


def generated_block(text: str, name: str) -> str:
    """The block ``name`` of a page (between its ``begin generated`` and ``end generated`` markers)."""
    begin, end = _markers(name)
    if begin not in text or end not in text:
        raise ValueError(f"no generated block {name!r} (markers {begin} ... {end})")
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n")


def write_generated(page, name: str, block: str) -> None:
    """Replace the generated block ``name`` of the Markdown file ``page`` by ``block``."""
    page = Path(page)
    text = page.read_text()
    begin, end = _markers(name)
    generated_block(text, name)  # raises if the page has no such block
    head, rest = text.split(begin, 1)
    tail = rest.split(end, 1)[1]
    page.write_text(f"{head}{begin}\n{block.strip(chr(10))}\n{end}{tail}")
