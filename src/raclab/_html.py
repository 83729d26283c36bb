"""HTML tables of plain values, shared by the report and the notebook ``_repr_html_`` methods.

Standard library and numpy only, so that a result class can import it lazily without
pulling matplotlib in. Values are escaped; numbers are shown with six significant digits,
NaN as ``N/A`` and ±inf as ``infinity`` (the conventions of the text tables).
"""

from __future__ import annotations

import html
import numbers

import numpy as np

from ._format import format_value
from .errors import invalid_type

#: Rows a notebook table shows before it says how many it left out.
MAX_ROWS = 50


def rows_of(data) -> tuple[list[str], list[list]]:
    """(columns, rows) of a list of dicts, a mapping (one name/value row each) or a DataFrame.

    A list of dicts takes its columns from the keys in order of first appearance (a key
    missing from a row leaves its cell empty). A mapping becomes a two-column table
    ``name | value``. A pandas DataFrame (anything with ``columns`` and ``itertuples``)
    keeps its columns; its index is not shown.
    """
    if hasattr(data, "columns") and hasattr(data, "itertuples"):
        columns = [str(c) for c in data.columns]
        return columns, [list(row) for row in data.itertuples(index=False, name=None)]
    if isinstance(data, dict) or (hasattr(data, "keys") and hasattr(data, "items")):
        return ["name", "value"], [[key, value] for key, value in data.items()]
    rows = []
    columns: list[str] = []
    for row in data:
        if not hasattr(row, "items"):
            raise invalid_type("rows", "a list of mappings (one per row), a mapping or a pandas "
                               "DataFrame", row)
        row = {str(key): value for key, value in row.items()}
        columns.extend(key for key in row if key not in columns)
        rows.append(row)
    return columns, [[row.get(c, "") for c in columns] for row in rows]


def table(data, *, caption: str = "", columns=None, max_rows: int | None = None,
          total_rows: int | None = None, transpose: bool = False,
          css_class: str = "raclab-table", table_id: str | None = None) -> str:
    """An escaped ``<table>`` of ``data`` (see :func:`rows_of`).

    Parameters
    ----------
    data : list of dict, mapping or DataFrame
    caption : str
        A ``<caption>`` (escaped).
    columns : sequence of str, optional
        The columns to show, in this order (default: all).
    max_rows : int, optional
        Show at most this many rows, then a row saying how many were left out.
    total_rows : int, optional
        How many rows the whole data has, when ``data`` holds only the first ones (a large
        batch is not converted whole for a table that shows 50 rows).
    transpose : bool
        One row per column and one column per row, headed by the first column's values
        (a few wide rows read better as a tall table).
    css_class, table_id : str
    """
    names, rows = rows_of(data)
    if columns is not None:
        keep = [names.index(c) for c in columns if c in names]
        names = [names[i] for i in keep]
        rows = [[row[i] for i in keep] for row in rows]
    if transpose and names:
        header = [names[0]] + [format_value(row[0]) for row in rows]
        rows = [[name] + [row[k] for row in rows] for k, name in enumerate(names) if k > 0]
        names = header
    total = len(rows) if total_rows is None else max(int(total_rows), len(rows))
    if max_rows is not None and len(rows) > max_rows:
        rows = rows[:max_rows]
    hidden = total - len(rows)
    attributes = f' class="{html.escape(css_class)}"'
    if table_id:
        attributes += f' id="{html.escape(table_id)}"'
    out = ['<div class="table-wrap">', f"<table{attributes}>"]
    if caption:
        out.append(f"<caption>{html.escape(caption)}</caption>")
    out.append("<thead><tr>" + "".join(f"<th>{html.escape(n)}</th>" for n in names)
               + "</tr></thead>")
    out.append("<tbody>")
    for row in rows:
        cells = []
        for value in row:
            numeric = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
            align = ' class="num"' if numeric else ""
            cells.append(f"<td{align}>{html.escape(format_value(value))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    if hidden:
        out.append(f'<tr><td colspan="{max(len(names), 1)}">… {hidden} more '
                   f'row{"s" if hidden != 1 else ""} not shown</td></tr>')
    out.append("</tbody></table></div>")
    return "\n".join(out)
