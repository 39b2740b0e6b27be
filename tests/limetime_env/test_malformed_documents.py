"""Malformed route JSON, TTOBench train JSON and efficiency-map CSV documents: loading raises a
``ValueError`` whose message names the field — never KeyError, TypeError, AttributeError or
IndexError from inside the loader (property tests, hypothesis)."""

from __future__ import annotations

import copy
import json
import math
from importlib import resources

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from limetime_env import EfficiencyMap, Route
from limetime_env.ttobench import vehicle_from_ttobench

SETTINGS = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

BAD_VALUES = st.sampled_from(
    [True, False, None, "500", "abc", [], [1.0], {}, {"a": 1}, math.nan, math.inf, -math.inf]
)
"""Values that are never a valid number in a document."""

NON_POSITIVE = st.sampled_from([0, 0.0, -1, -1e-9, -500.0])

ROUTE = Route.preset("thesis-3").to_dict()
SEGMENT_NUMBERS = ("length_m", "gradient_permil", "speed_limit_mps")
POSITIVE_SEGMENT = ("length_m", "speed_limit_mps")
TOP_NUMBERS = ("trip_time_s", "v_start_mps", "v_end_mps")


def _route_error(doc: object) -> str:
    with pytest.raises(ValueError) as info:
        Route.from_dict(doc, source="doc")  # type: ignore[arg-type]
    return str(info.value)


@SETTINGS
@given(
    k=st.integers(0, len(ROUTE["segments"]) - 1),
    key=st.sampled_from(SEGMENT_NUMBERS + ("curve_radius_m", "tunnel_cross_section_m2")),
    value=BAD_VALUES,
)
def test_segment_field_of_wrong_type_names_field_and_index(k, key, value):
    if value is None and key in ("curve_radius_m", "tunnel_cross_section_m2"):
        return  # null is valid there: straight track, open air
    doc = copy.deepcopy(ROUTE)
    doc["segments"][k][key] = value
    message = _route_error(doc)
    assert f"segments[{k}]" in message and key in message


@SETTINGS
@given(
    k=st.integers(0, len(ROUTE["segments"]) - 1),
    key=st.sampled_from(POSITIVE_SEGMENT + ("curve_radius_m", "tunnel_cross_section_m2")),
    value=NON_POSITIVE,
)
def test_segment_field_that_must_be_positive(k, key, value):
    doc = copy.deepcopy(ROUTE)
    doc["segments"][k][key] = value
    message = _route_error(doc)
    assert f"segments[{k}]" in message


@SETTINGS
@given(
    k=st.integers(0, len(ROUTE["segments"]) - 1),
    key=st.sampled_from(("length_m", "speed_limit_mps")),
)
def test_missing_segment_key_is_named(k, key):
    doc = copy.deepcopy(ROUTE)
    del doc["segments"][k][key]
    message = _route_error(doc)
    assert f"segments[{k}]" in message
    assert "length_m" in message or "speed_limit" in message


@SETTINGS
@given(key=st.sampled_from(TOP_NUMBERS), value=BAD_VALUES)
def test_top_level_number_of_wrong_type(key, value):
    doc = copy.deepcopy(ROUTE)
    doc[key] = value
    assert key in _route_error(doc)


@SETTINGS
@given(
    key=st.sampled_from(("segments", "trip_time_s", "name", "metadata", "timing_points")),
    value=st.sampled_from([None, 5, True, "x", [], {}, [1, 2], [[1, 2, 3]]]),
)
def test_top_level_structure(key, value):
    doc = copy.deepcopy(ROUTE)
    doc[key] = value
    if key in ("name",) and isinstance(value, str):
        return
    if key in ("metadata",) and (value is None or value == {}):
        return
    if key == "timing_points" and value in (None, []):
        return
    if key == "trip_time_s" and type(value) is int:
        return  # a number of seconds: valid
    assert key in _route_error(doc)


@SETTINGS
@given(
    doc=st.one_of(
        st.none(),
        st.booleans(),
        st.integers(),
        st.text(max_size=5),
        st.lists(st.integers(), max_size=3),
        st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
    )
)
def test_arbitrary_documents_are_value_errors(doc):
    _route_error(doc)


@SETTINGS
@given(data=st.data())
def test_segment_mutations_never_crash(data):
    """Random edits of random segment fields: a ValueError or a valid route, nothing else."""
    doc = copy.deepcopy(ROUTE)
    for _ in range(data.draw(st.integers(1, 3))):
        k = data.draw(st.integers(0, len(doc["segments"]) - 1))
        key = data.draw(st.sampled_from(SEGMENT_NUMBERS + ("curve_radius_m", "extra")))
        value = data.draw(st.one_of(BAD_VALUES, NON_POSITIVE, st.floats(-1e12, 1e12)))
        doc["segments"][k][key] = value
    try:
        Route.from_dict(doc, source="doc")
    except ValueError as err:
        assert "segments[" in str(err) or "doc" in str(err)


def test_bool_length_is_rejected_with_segment_index():
    doc = copy.deepcopy(ROUTE)
    doc["segments"][2]["length_m"] = True
    assert "segments[2].length_m must be a number, got True" in _route_error(doc)


def test_nan_in_route_file_is_rejected(tmp_path):
    path = tmp_path / "r.json"
    path.write_text(json.dumps(ROUTE).replace('"trip_time_s": 500.0', '"trip_time_s": NaN'))
    with pytest.raises(ValueError, match="NaN"):
        Route.load(path)


# ----------------------------------------------------------------------------- TTOBench train
TRAIN = json.loads(
    resources.files("limetime_env")
    .joinpath("data/ttobench/trains/NL_Intercity_VIRM6.json")
    .read_text()
)


def _leaves(doc, prefix=()):
    """Paths to the numeric leaves of a JSON document."""
    if isinstance(doc, dict):
        for key, value in doc.items():
            yield from _leaves(value, (*prefix, key))
    elif isinstance(doc, int | float) and not isinstance(doc, bool):
        yield prefix


TRAIN_LEAVES = [p for p in _leaves(TRAIN) if p[0] != "metadata"]


def _set(doc, path, value):
    for key in path[:-1]:
        doc = doc[key]
    doc[path[-1]] = value


@SETTINGS
@given(path=st.sampled_from(TRAIN_LEAVES), value=BAD_VALUES)
def test_train_field_of_wrong_type_is_a_value_error(path, value):
    doc = copy.deepcopy(TRAIN)
    _set(doc, path, value)
    try:
        vehicle_from_ttobench(doc)
    except ValueError as err:
        assert any(str(key) in str(err) for key in path), (path, str(err))
        return
    # only optional fields may take null (then the documented default applies)
    assert value is None, (path, value)


# ----------------------------------------------------------------------------- map CSV
MAP_CSV = EfficiencyMap.preset("thesis-table9").to_csv()
MAP_LINES = MAP_CSV.splitlines()
DATA_ROWS = [k for k, line in enumerate(MAP_LINES) if line and line[0] in "-0123456789"]
HEADER = next(k for k, line in enumerate(MAP_LINES) if line.startswith("torque_lo_Nm"))


def _map_error(text: str, tmp_path) -> str:
    path = tmp_path / "m.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        EfficiencyMap.from_csv(path)
    assert str(path) in str(info.value)
    return str(info.value)


@SETTINGS
@given(
    row=st.sampled_from(DATA_ROWS),
    cell=st.integers(0, 6),
    value=st.sampled_from(["", "abc", "nan", "inf", "-inf", "0", "-0.5", "1.5", "true", "[]"]),
)
def test_bad_map_cell_names_row(tmp_path, row, cell, value):
    lines = list(MAP_LINES)
    cells = lines[row].split(",")
    cells[cell] = value
    lines[row] = ",".join(cells)
    try:
        EfficiencyMap._parse_csv("\n".join(lines), "m", source="m.csv")
    except ValueError as err:
        message = str(err)
        assert "m.csv" in message or "EfficiencyMap" in message
        assert "row" in message or "efficiency" in message or "edges" in message
        return
    # a changed torque edge may still tile the axis; a changed efficiency never passes
    assert cell < 2 and value in ("0", "-0.5", "1.5")


@SETTINGS
@given(
    row=st.sampled_from(DATA_ROWS),
    change=st.sampled_from(["drop_cell", "extra_cell", "drop_row", "empty_row", "quote"]),
)
def test_bad_map_rows(tmp_path, row, change):
    lines = list(MAP_LINES)
    if change == "drop_cell":
        lines[row] = lines[row].rsplit(",", 1)[0]
    elif change == "extra_cell":
        lines[row] += ",0.9"
    elif change == "drop_row":
        del lines[row]
    elif change == "empty_row":
        lines[row] = ",,,,,,"
    else:
        lines[row] = '"' + lines[row]
    try:
        EfficiencyMap._parse_csv("\n".join(lines), "m", source="m.csv")
    except ValueError as err:
        assert "m.csv" in str(err) or "EfficiencyMap" in str(err)
        return
    assert change == "drop_row" and row in (DATA_ROWS[0], DATA_ROWS[-1])  # still tiles


@SETTINGS
@given(
    cell=st.integers(0, 6),
    value=st.sampled_from(["", "x", "0-", "-", "600-0", "0-600-1200", "a-b", "nan-600"]),
)
def test_bad_map_header(tmp_path, cell, value):
    lines = list(MAP_LINES)
    cells = lines[HEADER].split(",")
    cells[cell] = value
    lines[HEADER] = ",".join(cells)
    with pytest.raises(ValueError, match="m.csv"):
        EfficiencyMap._parse_csv("\n".join(lines), "m", source="m.csv")


@pytest.mark.parametrize(
    "text",
    ["", "\n\n", "# only a comment\n", "torque_lo_Nm,torque_hi_Nm,0-600\n", "a,b,c\n1,2,3\n"],
)
def test_empty_or_headerless_maps(tmp_path, text):
    _map_error(text, tmp_path)


def test_binary_map_file_is_a_value_error(tmp_path):
    path = tmp_path / "m.csv"
    path.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(ValueError, match="m.csv"):
        EfficiencyMap.from_csv(path)
