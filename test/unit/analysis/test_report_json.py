"""analysis.json written from the summary and the table's members made apart
(slip_ros.analysis.report.json_members, made while the figures are drawn): byte for byte
the document json.dump writes of both at once (indent 1, NaN as null), for strings with
line breaks, quotes and non-ASCII, nested lists and dicts, empty ones, and no table; a
summary that would clash with the members is refused."""

import json
import math

import numpy as np
import pytest

from slip_ros.analysis import report
from slip_ros.analysis.report import clean, json_members, write_json
from slip_ros.analysis.stride_table import COLUMNS


class _Table:
    """What write_json reads of a StrideTable: its rows."""

    def __init__(self, rows):
        self._rows = rows

    def rows(self):
        return self._rows


def _reference(info, table) -> str:
    """The document as json.dump writes it in one piece."""
    doc = dict(info)
    doc["columns"] = {n: {"unit": u, "description": t} for n, (u, t) in COLUMNS.items()}
    doc["table"] = table.rows() if table is not None else []
    return json.dumps(clean(doc), indent=1, allow_nan=False) + "\n"


INFO = {
    "bag": '/tmp/a "quoted"\nbag é',
    "strides": 2,
    "duration_s": float("nan"),
    "topics": {"/slip/apex": np.int64(3), "/slip/state": 7},
    "warnings": ["one\ttab", "two {braces} [brackets], commas"],
    "errors": [],
    "empty": {},
    "robot": {"assumed": {"mass": 4.0}, "recorded": [{"k": [1, [2, math.inf]]}]},
    "outputs": {"csv": "/x/strides.csv"},
}
ROWS = [
    {"stride": 0, "t_s": 0.0, "speed_mps": 1.0000000000000002, "notes": "a\nb", "ok": True},
    {"stride": 1, "t_s": 0.31, "speed_mps": float("nan"), "notes": "", "ok": False},
]


@pytest.mark.parametrize("table", [_Table(ROWS), _Table([]), None])
def test_the_document_is_json_dumps_of_both(tmp_path, table):
    path = write_json(INFO, table, tmp_path / "given.json", json_members(table))
    assert path.read_text(encoding="utf-8") == _reference(INFO, table)
    made_here = write_json(INFO, table, tmp_path / "here.json")
    assert made_here.read_bytes() == path.read_bytes()
    assert json.loads(path.read_text())["table"] == json.loads(_reference(INFO, table))["table"]


@pytest.mark.parametrize("info", [{}, {"table": []}, dict(INFO, columns=1)])
def test_a_clashing_summary_is_refused(tmp_path, info):
    with pytest.raises(ValueError, match="summary without 'columns' and 'table'"):
        report.write_json(info, None, tmp_path / "x.json")
    assert not (tmp_path / "x.json").exists()
