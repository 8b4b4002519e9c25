"""report.table2: Table II bolded over its nine cells."""

from __future__ import annotations

import pytest
from report_fixtures import full_results, line_of, write

from socialnav_lib.report.build import build_report

# fixture runs often differ by a constant (up to rounding): scipy warns, the test is still right
pytestmark = pytest.mark.filterwarnings("ignore:Precision loss:RuntimeWarning")


def test_table_ii_bold_over_nine_cells(tmp_path):
    write(tmp_path, full_results())
    section = build_report(tmp_path).split("## Table II")[1].split("### Paper vs ours")[0]
    row = line_of(section, "| TransformerConv |").split(" | ")
    assert row[1].startswith("**0.010") and row[2].startswith("**0.010")  # mean, max pooling
    assert not line_of(section, "| GATv2Conv |").split(" | ")[1].startswith("**")
