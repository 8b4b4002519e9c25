"""results: the partial reading of a results file (what the report reads)."""

from __future__ import annotations

import pytest

from socialnav_lib.core.result_checks import check_values
from socialnav_lib.core.results import TSNE, Fit, OpenLoop


def test_a_partial_reading_names_a_missing_field_only_where_it_is_read():
    check = OpenLoop.partial({"per_scenario": {"1": {}}, "n_runs": 5}, "open_loop.json")
    assert check.per_scenario == {"1": {}} and check.n_runs == 5
    assert check.get("n_demos", "?") == "?" and check.get("n_runs", "?") == 5
    with pytest.raises(
        ValueError,
        match=r"open_loop\.json: missing field 'n_demos' \(written by stage simulation_eval\)",
    ):
        _ = check.n_demos
    with pytest.raises(AttributeError):
        _ = check.no_such_field
    with pytest.raises(AttributeError, match="no field 'no_such_field'"):
        check.get("no_such_field")
    assert OpenLoop.partial(check) is check


def test_a_partial_reading_checks_types_and_names_unknown_fields():
    with pytest.raises(ValueError, match=r"fit\.json: field 'n_demos': expected int"):
        Fit.partial({"n_demos": "2"})
    with pytest.raises(ValueError, match=r"x\.json: unknown field\(s\) 'n_demo'"):
        Fit.partial({"n_demo": 2}, "x.json")
    with pytest.raises(ValueError, match=r"fit\.json: expected a JSON object, got list"):
        Fit.partial([])
    with pytest.raises(ValueError, match=r"fit\.json: missing field 'every'"):
        Fit.from_json({"n_demos": 2})  # the stages' reading still needs every field


def test_optional_fields_read_as_none_and_require_names_them():
    old = TSNE.partial({"raw": {}})  # older than the clustering tests: no format, no tests
    assert old.format is None and old.get("format", 1) == 1
    with pytest.raises(ValueError, match=r"tsne\.json: missing field 'tests'"):
        old.require("tests")
    assert TSNE.partial({"tests": {"k": 5}}).require("tests") == {"k": 5}
    assert Fit.partial({"deviations": ["d"]}).get("deviations", []) == ["d"]


def test_a_method_may_have_fewer_runs_but_each_list_one_value_per_run():
    def sim(b_x, b_y, n_runs=5):
        a = {"x": [1.0] * 5, "y": [2.0] * 5}
        return {"n_runs": n_runs, "methods": {"A": a, "B": {"x": b_x, "y": b_y}}}

    check_values("sim_eval.json", sim([1.0] * 3, [2.0] * 3))  # an ablation on 3 of 5 runs
    with pytest.raises(ValueError, match=r"'methods.B.y': 2 values, expected one per run as"):
        check_values("sim_eval.json", sim([1.0] * 3, [2.0] * 2))
    with pytest.raises(ValueError, match=r"'methods.B.x': 6 values, .*n_runs = 5"):
        check_values("sim_eval.json", sim([1.0] * 6, [2.0] * 6))
    with pytest.raises(ValueError, match=r"5 values, .*n_runs = 6"):
        check_values("sim_eval.json", sim([1.0] * 3, [2.0] * 3, n_runs=6))
