"""One table type for every report: rendered as HTML (the report page) and as Markdown
(``tables.md``, the docs)."""

from __future__ import annotations

import html
from dataclasses import dataclass, field


def cell(v) -> str:
    """A value as a table cell: None is empty, floats without trailing zeros (``%g``)."""
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


@dataclass
class Table:
    """``columns`` (header cells) and ``rows`` (lists of cells, each a value or a string);
    ``title`` above it, ``note`` below it; ``emphasis`` marks rows (by index) set in italics
    (the thesis's rows beside ours)."""

    columns: list[str]
    rows: list[list] = field(default_factory=list)
    title: str = ""
    note: str = ""
    emphasis: set[int] = field(default_factory=set)

    def add(self, row: list, emphasis: bool = False) -> None:
        if len(row) != len(self.columns):
            raise ValueError(f"a row of table {self.title!r} needs {len(self.columns)} cells, got {len(row)}")
        if emphasis:
            self.emphasis.add(len(self.rows))
        self.rows.append(list(row))

    def markdown(self) -> str:
        lines = [f"**{self.title}**", ""] if self.title else []
        lines += ["| " + " | ".join(self.columns) + " |", "|" + "---|" * len(self.columns)]
        for i, r in enumerate(self.rows):
            cells = [cell(v) for v in r]
            if i in self.emphasis:
                cells[0] = f"*{cells[0]}*"
            lines.append("| " + " | ".join(cells) + " |")
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines) + "\n"

    def html(self, title: bool = True) -> str:
        """The table as HTML; ``title`` false leaves out its title (a section heading says it)."""
        head = "".join(f"<th>{html.escape(c)}</th>" for c in self.columns)
        body = []
        for i, r in enumerate(self.rows):
            cells = "".join(f"<td>{html.escape(cell(v))}</td>" for v in r)
            body.append(f"<tr class='thesis'>{cells}</tr>" if i in self.emphasis else f"<tr>{cells}</tr>")
        top = f"<h3>{html.escape(self.title)}</h3>" if self.title and title else ""
        note = f"<p>{html.escape(self.note)}</p>" if self.note else ""
        return f"{top}<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>{note}"
