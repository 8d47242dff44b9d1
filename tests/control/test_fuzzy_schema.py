"""Fuzzy system schema: validation errors name the path; JSON round trip."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control.fuzzy import FuzzySystem, paper_fuzzy_pid, validate_fis


def base() -> dict:
    return {
        "inputs": [
            {
                "name": "e",
                "range": [-1.0, 1.0],
                "terms": {
                    "Low": ["tri", [-1.0, -1.0, 0.0]],
                    "Good": ["trap", [-0.5, -0.1, 0.1, 0.5]],
                    "High": ["gauss", [1.0, 0.4]],
                },
            },
            {"name": "de", "range": [-2.0, 2.0], "terms": {"Any": ["trap", [-2, -2, 2, 2]]}},
        ],
        "outputs": [
            {
                "name": "kp",
                "range": [0.0, 1.0],
                "terms": {"L": ["gauss", [0.0, 0.2]], "B": ["tri", [0.5, 1.0, 1.0]]},
            }
        ],
        "rules": [
            {"if": {"e": "Low", "de": "Any"}, "then": {"kp": "L"}},
            {"if": {"e": "High"}, "then": {"kp": "B"}},
        ],
        "and": "prod",
        "implication": "min",
        "aggregation": "max",
        "defuzzification": "centroid",
        "resolution": 101,
    }


def mutate(path: str, value=None, delete: bool = False) -> dict:
    """Copy of base() with the item at a slash-separated path replaced or deleted."""
    d = base()
    *parents, last = path.split("/")
    node = d
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node[p]
    key = int(last) if isinstance(node, list) else last
    if delete:
        del node[key]
    else:
        node[key] = value
    return d


def test_valid_dict_round_trips_exactly():
    d = base()
    fis = FuzzySystem.from_dict(copy.deepcopy(d))
    assert fis.to_dict() == d
    assert FuzzySystem.from_dict(fis.to_dict()) == fis
    assert fis.input_names == ("e", "de") and fis.output_names == ("kp",)


def test_defaults_filled():
    d = base()
    for k in ("and", "implication", "aggregation", "defuzzification", "resolution"):
        del d[k]
    out = FuzzySystem.from_dict(d).to_dict()
    assert (out["and"], out["implication"], out["aggregation"]) == ("min", "min", "max")
    assert (out["defuzzification"], out["resolution"]) == ("centroid", 201)


def test_numpy_integer_resolution_accepted():
    assert FuzzySystem.from_dict(mutate("resolution", np.int64(51))).spec.resolution == 51


@pytest.mark.parametrize("fis", [paper_fuzzy_pid(), FuzzySystem.from_dict(base())])
def test_json_round_trip(tmp_path, fis):
    p1 = fis.to_json(tmp_path / "a.json")
    back = FuzzySystem.from_json(p1)
    assert back == fis and back.to_dict() == fis.to_dict()
    assert hash(back) == hash(fis)
    p2 = back.to_json(tmp_path / "b.json")
    assert p1.read_text() == p2.read_text()
    for a, b in zip(back.packed, fis.packed, strict=True):
        np.testing.assert_array_equal(a, b)


def test_system_is_frozen():
    fis = FuzzySystem.from_dict(base())
    with pytest.raises(AttributeError):
        fis.spec = None
    with pytest.raises(ValueError):
        fis.packed[7][0, 0] = 2.0


CASES = [
    # (mutation, expected field, text expected in the message)
    (("inputs/0/terms/Low", ["tri", [0.5, 0.2, 0.9]]), "fis.inputs[0].terms.Low", "a <= b <= c"),
    (("inputs/0/terms/Low", ["tri", [0.5, 0.5, 0.5]]), "fis.inputs[0].terms.Low", "a < c"),
    (("inputs/0/terms/Low", ["tri", [0.1, 0.5]]), "fis.inputs[0].terms.Low", "tri [a, b, c]"),
    (("inputs/0/terms/Good", ["trap", [0, 1, 0.5, 2]]), "fis.inputs[0].terms.Good", "c <= d"),
    (("inputs/0/terms/Good", ["trap", [1, 1, 1, 1]]), "fis.inputs[0].terms.Good", "a < d"),
    (("inputs/0/terms/High", ["gauss", [0.0, 0.0]]), "fis.inputs[0].terms.High", "sigma > 0"),
    (("outputs/0/terms/L", ["gauss", [0.0, -1]]), "fis.outputs[0].terms.L", "sigma > 0"),
    (("inputs/0/terms/High", ["gauss", [0.0, "x"]]), "fis.inputs[0].terms.High", "gauss"),
    (("inputs/0/terms/High", ["gauss", [np.nan, 1]]), "fis.inputs[0].terms.High", "gauss"),
    (("inputs/0/terms/Low", ["tria", [0, 1, 2]]), "fis.inputs[0].terms.Low", "'tri', 'trap'"),
    (("inputs/0/terms/Low", 3.0), "fis.inputs[0].terms.Low", "[type, params]"),
    (("inputs/0/terms", {}), "fis.inputs[0].terms", "non-empty"),
    (("inputs/0/range", [1.0, 1.0]), "fis.inputs[0].range", "lo < hi"),
    (("inputs/0/range", [2.0, 1.0]), "fis.inputs[0].range", "lo < hi"),
    (("inputs/0/range", [0.0, np.inf]), "fis.inputs[0].range[1]", "lo < hi"),
    (("inputs/0/range", [0.0]), "fis.inputs[0].range", "[lo, hi]"),
    (("outputs/0/range", ["0", 1]), "fis.outputs[0].range[0]", "[lo, hi]"),
    (("inputs/0/name", ""), "fis.inputs[0].name", "non-empty string"),
    (("inputs/1/name", "e"), "fis.inputs[1].name", "unique"),
    (("outputs/0/name", "de"), "fis.outputs[0].name", "unique"),
    (("inputs/0/colour", "red"), "fis.inputs[0].colour", "known keys only: name, range, terms"),
    (("rules/0/else", {}), "fis.rules[0].else", "known keys only: if, then"),
    (("colour", 1), "fis.colour", "known keys only: inputs, outputs, rules, and"),
    (("rules/0/if", {"zz": "Low"}), "fis.rules[0].if", "input names 'e', 'de'"),
    (("rules/0/if", {"e": "Huge"}), "fis.rules[0].if.e", "'Low', 'Good', 'High'"),
    (("rules/0/if", {"kp": "L"}), "fis.rules[0].if", "input names"),
    (("rules/0/if", {}), "fis.rules[0].if", "non-empty"),
    (("rules/0/then", {"e": "Low"}), "fis.rules[0].then", "output names 'kp'"),
    (("rules/1/then", {"kp": "M"}), "fis.rules[1].then.kp", "'L', 'B'"),
    (("rules/1/then", {}), "fis.rules[1].then", "non-empty"),
    (("rules", []), "fis.rules", "non-empty list"),
    (("outputs", []), "fis.outputs", "non-empty list"),
    (("and", "max"), "fis.and", "'min' or 'prod'"),
    (("implication", "prod"), "fis.implication", "'min'"),
    (("aggregation", "sum"), "fis.aggregation", "'max'"),
    (("defuzzification", "mom"), "fis.defuzzification", "'centroid'"),
    (("resolution", 2), "fis.resolution", "[3, "),
    (("resolution", 10.0), "fis.resolution", "integer"),
    (("resolution", True), "fis.resolution", "integer"),
]


@pytest.mark.parametrize(
    ("mutation", "field", "text"), CASES, ids=[c[1] + ":" + c[2] for c in CASES]
)
def test_invalid_input_names_the_path(mutation, field, text):
    with pytest.raises(ConfigError) as info:
        FuzzySystem.from_dict(mutate(*mutation))
    err = info.value
    msg = str(err)
    assert err.field == field
    assert msg.startswith(f"{field}: value ") and "\n" not in msg
    assert text in msg


@pytest.mark.parametrize(("key", "field"), [("inputs", "fis.inputs"), ("rules", "fis.rules")])
def test_missing_key(key, field):
    with pytest.raises(ConfigError, match="required key") as info:
        FuzzySystem.from_dict(mutate(key, delete=True))
    assert info.value.field == field


def test_missing_variable_key():
    with pytest.raises(ConfigError) as info:
        FuzzySystem.from_dict(mutate("outputs/0/range", delete=True))
    assert info.value.field == "fis.outputs[0].range"


def test_not_a_dict():
    with pytest.raises(ConfigError) as info:
        validate_fis([1, 2])
    assert info.value.field == "fis"


def test_json_file_errors(tmp_path):
    text = json.dumps(base())
    dup = text.replace('"High": ["gauss"', '"Low": ["tri", [0, 0.5, 1]], "High": ["gauss"')
    (tmp_path / "dup.json").write_text(dup)
    with pytest.raises(ConfigError, match="duplicate keys"):
        FuzzySystem.from_json(tmp_path / "dup.json")
    (tmp_path / "bad.json").write_text(text[:-5])
    with pytest.raises(ConfigError, match="line 1") as info:
        FuzzySystem.from_json(tmp_path / "bad.json")
    assert info.value.field == "fis_path"
    with pytest.raises(ConfigError, match="readable file"):
        FuzzySystem.from_json(tmp_path / "missing.json")
    (tmp_path / "inv.json").write_text(json.dumps(mutate("and", "or")))
    with pytest.raises(ConfigError, match=r"^fis\.and: "):
        FuzzySystem.from_json(tmp_path / "inv.json")
