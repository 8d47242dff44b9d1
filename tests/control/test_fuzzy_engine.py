"""Mamdani engine: scikit-fuzzy as oracle, compiled kernel vs numpy reference, paper system."""

from __future__ import annotations

import itertools

import numba
import numpy as np
import pandas as pd
import pytest
import skfuzzy as fuzz

from semiactive.base.errors import ConfigError
from semiactive.benchmarks.fuzzy import bench_fuzzy, skfuzzy_eval, skfuzzy_simulation
from semiactive.control.fuzzy import (
    RULE_TABLE,
    FuzzySystem,
    eval_csv,
    export_builtin,
    fis_eval,
    paper_fuzzy_pid,
)
from semiactive.control.fuzzy.engine import _grid_weights, _mf, membership

KINDS = ("tri", "trap", "gauss")

# scikit-fuzzy 0.5 calls np.maximum with a positional out argument.
pytestmark = pytest.mark.filterwarnings("ignore:Passing more than 2 positional:DeprecationWarning")


def assert_close(actual, desired, atol):
    """|actual - desired| <= atol elementwise (atol may be an array, e.g. per output)."""
    actual, desired = np.asarray(actual), np.asarray(desired)
    err = np.abs(actual - desired)
    assert np.all(err <= atol), f"max error {err.max():.3g} (atol {np.min(atol):.3g})"


def random_system(seed: int, and_mode: str = "min") -> FuzzySystem:
    """A seeded random system: 1-3 inputs, 1-2 outputs, 2-4 terms of all three types."""
    rng = np.random.default_rng(seed)
    n_in, n_out = int(rng.integers(1, 4)), int(rng.integers(1, 3))
    n_terms = rng.integers(2, 5, size=n_in + n_out)
    # Cycle a shuffled type list over all terms so that every type occurs (>= 4 terms).
    kinds = itertools.cycle(rng.permutation(KINDS))

    def variable(name: str, nt: int) -> dict:
        lo = float(rng.uniform(-5, 5))
        hi = lo + float(rng.uniform(0.5, 10))
        step = (hi - lo) / (nt - 1)
        terms = {}
        for k, c in enumerate(np.linspace(lo, hi, nt) + rng.normal(0, 0.05 * (hi - lo), nt)):
            kind = next(kinds)
            if kind == "tri":
                p = [c - step * rng.uniform(0.6, 1.5), c, c + step * rng.uniform(0.6, 1.5)]
            elif kind == "trap":
                w = step * rng.uniform(0, 0.3, 2)
                p = [c - step * rng.uniform(0.8, 1.5), c - w[0], c + w[1]]
                p.append(c + step * rng.uniform(0.8, 1.5))
            else:
                p = [c, step * rng.uniform(0.35, 0.7)]
            terms[f"T{k}"] = [kind, [float(v) for v in p]]
        return {"name": name, "range": [lo, hi], "terms": terms}

    inputs = [variable(f"x{i}", n_terms[i]) for i in range(n_in)]
    outputs = [variable(f"y{o}", n_terms[n_in + o]) for o in range(n_out)]
    rules, seen = [], set()
    for combo in itertools.product(*(list(v["terms"]) for v in inputs)):
        if rng.random() > 0.6 or len(rules) >= 30:
            continue
        keep = rng.random(n_in) > 0.2
        keep[rng.integers(n_in)] = True
        ante = {inputs[i]["name"]: t for i, t in enumerate(combo) if keep[i]}
        if tuple(ante.items()) in seen:
            continue
        seen.add(tuple(ante.items()))
        outs = rng.random(n_out) < 0.8
        outs[rng.integers(n_out)] = True
        then = {
            v["name"]: str(rng.choice(list(v["terms"])))
            for v, o in zip(outputs, outs, strict=True)
            if o
        }
        rules.append({"if": ante, "then": then})
    res = int(rng.choice([101, 201, 401]))
    return FuzzySystem.from_dict(
        {"inputs": inputs, "outputs": outputs, "rules": rules, "and": and_mode, "resolution": res}
    )


def uniform_points(system: FuzzySystem, n: int, seed: int, margin: float = 0.0) -> np.ndarray:
    rg = system.input_ranges
    w = rg[:, 1] - rg[:, 0]
    rng = np.random.default_rng(seed)
    return rng.uniform(rg[:, 0] - margin * w, rg[:, 1] + margin * w, size=(n, len(rg)))


def check_against_skfuzzy(system: FuzzySystem, points: np.ndarray) -> int:
    """Compare with scikit-fuzzy within 1e-3 of each output range; return compared count."""
    sim = skfuzzy_simulation(system)
    ours = system.evaluate(points)
    rg = system.output_ranges
    width, centre = rg[:, 1] - rg[:, 0], rg.mean(axis=1)
    compared = 0
    for x, y in zip(points, ours, strict=True):
        ref = skfuzzy_eval(sim, system, x)
        fired = np.isfinite(ref)
        # scikit-fuzzy gives no output when nothing fires; we give the centre of the range.
        assert_close(y[~fired], centre[~fired], 1e-15)
        assert_close(y[fired], ref[fired], 1e-3 * width[fired])
        compared += int(fired.sum())
    return compared


def test_paper_system_matches_skfuzzy():
    fis = paper_fuzzy_pid()
    pts = uniform_points(fis, 200, seed=1)
    assert check_against_skfuzzy(fis, pts) == 200 * 3


@pytest.mark.parametrize(
    ("seed", "and_mode"), [(0, "min"), (1, "min"), (14, "min"), (2, "prod"), (9, "prod")]
)
def test_random_systems_match_skfuzzy(seed, and_mode):
    fis = random_system(seed, and_mode)
    pts = uniform_points(fis, 200, seed=100 + seed)
    compared = check_against_skfuzzy(fis, pts)
    assert compared >= 0.5 * 200 * len(fis.output_names)  # the oracle mostly fires


def test_random_systems_cover_all_term_types():
    kinds = set()
    for seed in range(4):
        spec = random_system(seed).spec
        for v in (*spec.inputs, *spec.outputs):
            kinds |= {k for k, _ in v.terms.values()}
    assert kinds == set(KINDS)


@pytest.mark.parametrize("seed", [*range(12), 14])
def test_kernel_matches_reference(seed):
    fis = random_system(seed, "prod" if seed % 2 else "min")
    pts = uniform_points(fis, 1000, seed=seed, margin=0.2)
    width = np.diff(fis.output_ranges, axis=1).ravel()
    assert_close(fis.evaluate(pts), fis.evaluate_reference(pts), 1e-12 * width)


def test_paper_kernel_matches_reference():
    fis = paper_fuzzy_pid()
    pts = uniform_points(fis, 2000, seed=5, margin=0.2)
    np.testing.assert_allclose(fis.evaluate(pts), fis.evaluate_reference(pts), rtol=0, atol=1e-12)


def test_out_of_range_inputs_are_clipped():
    fis = random_system(7)
    pts = uniform_points(fis, 300, seed=9, margin=1.0)
    rg = fis.input_ranges
    clipped = np.clip(pts, rg[:, 0], rg[:, 1])
    assert (pts != clipped).any()
    np.testing.assert_array_equal(fis.evaluate(pts), fis.evaluate(clipped))
    np.testing.assert_array_equal(fis.evaluate_reference(pts), fis.evaluate_reference(clipped))
    # scikit-fuzzy clips too (clip_to_bounds=True)
    sim = skfuzzy_simulation(fis)
    far = pts[np.any(pts != clipped, axis=1)][:5]
    for x in far:
        ref = skfuzzy_eval(sim, fis, x)
        ok = np.isfinite(ref)
        width = np.diff(fis.output_ranges, axis=1).ravel()
        assert_close(fis.evaluate(x[None])[0][ok], ref[ok], 1e-3 * width[ok])


def test_no_rule_fires_gives_centre_and_skfuzzy_gives_nothing():
    fis = FuzzySystem.from_dict(
        {
            "inputs": [{"name": "x", "range": [0, 1], "terms": {"A": ["tri", [0.5, 0.75, 1.0]]}}],
            "outputs": [{"name": "y", "range": [2, 6], "terms": {"B": ["gauss", [5, 0.5]]}}],
            "rules": [{"if": {"x": "A"}, "then": {"y": "B"}}],
        }
    )
    pts = np.array([[0.2], [0.8]])
    out = fis.evaluate(pts)
    assert out[0, 0] == 4.0
    assert_close(out, fis.evaluate_reference(pts), 1e-12)
    sim = skfuzzy_simulation(fis)
    assert np.isnan(skfuzzy_eval(sim, fis, pts[0])[0])  # lenient: the output is left out
    assert abs(out[1, 0] - skfuzzy_eval(sim, fis, pts[1])[0]) < 4e-3


@pytest.mark.parametrize(
    ("kind", "params"),
    [
        ("tri", (0.0, 0.0, 1.0)),
        ("tri", (0.0, 1.0, 1.0)),
        ("tri", (-1.0, 0.3, 2.0)),
        ("trap", (0.0, 0.0, 1.0, 2.0)),
        ("trap", (-1.0, 0.0, 0.0, 2.0)),
        ("trap", (-1.0, 0.0, 1.0, 1.0)),
        ("trap", (-1.0, -1.0, 1.0, 1.0)),
        ("gauss", (0.2, 0.3)),
    ],
)
def test_membership_functions_match_skfuzzy(kind, params):
    x = np.union1d(np.linspace(-2, 3, 1001), params)
    ref = {
        "tri": lambda: fuzz.trimf(x, list(params)),
        "trap": lambda: fuzz.trapmf(x, list(params)),
        "gauss": lambda: fuzz.gaussmf(x, *params),
    }[kind]()
    np.testing.assert_allclose(membership(kind, params, x), ref, rtol=0, atol=1e-15)
    p = np.array(list(params) + [0.0] * (4 - len(params)))
    code = {"tri": 0, "trap": 1, "gauss": 2}[kind]
    compiled = np.array([_mf(code, p, v) for v in x])
    np.testing.assert_allclose(compiled, ref, rtol=0, atol=1e-15)


def test_centroid_weights_match_skfuzzy_centroid():
    rng = np.random.default_rng(3)
    grid = np.linspace(-1.5, 2.5, 57)
    wa, wm = _grid_weights(grid - grid[0])
    for _ in range(20):
        mu = rng.random(grid.size) * (rng.random(grid.size) > 0.3)
        ours = grid[0] + wm @ mu / (wa @ mu)
        assert abs(ours - fuzz.defuzz(grid, mu, "centroid")) < 1e-12


def test_packed_layout_and_call_from_njit():
    fis = random_system(4)
    packed = fis.packed
    assert len(packed) == 12
    for a in packed:
        assert isinstance(a, np.ndarray)
        assert a.dtype in (np.int64, np.float64)
        assert not a.flags.writeable
    n_in, n_out = len(fis.input_names), len(fis.output_names)
    assert packed[0].shape == (n_in, 2) and packed[10].shape == (n_out, 2)
    assert packed[7].shape[1] == fis.spec.resolution

    @numba.njit
    def controller(p, pts):
        out = np.empty((pts.shape[0], p[10].shape[0]))
        for k in range(pts.shape[0]):
            fis_eval(*p, pts[k], out[k])
        return out

    pts = uniform_points(fis, 50, seed=2)
    np.testing.assert_array_equal(controller(packed, pts), fis.evaluate(pts))


def test_nan_input():
    fis = paper_fuzzy_pid()
    out = np.zeros(3)
    fis_eval(*fis.packed, np.array([np.nan, 0.0]), out)
    assert np.isnan(out).all()
    with pytest.raises(ConfigError, match=r"points\[1\]\.de"):
        fis.evaluate(np.array([[0.0, 0.0], [0.0, np.inf]]))


def test_evaluate_inputs():
    fis = paper_fuzzy_pid()
    pts = uniform_points(fis, 10, seed=0)
    as_dict = fis.evaluate({"de": pts[:, 1], "e": pts[:, 0], "extra": 1.0})
    np.testing.assert_array_equal(as_dict, fis.evaluate(pts))
    assert fis.evaluate({"e": 0.01, "de": 0.1}).shape == (1, 3)
    with pytest.raises(ConfigError, match="missing"):
        fis.evaluate({"e": pts[:, 0]})
    with pytest.raises(ConfigError, match=r"shape \(n, 2\)"):
        fis.evaluate(pts[:, :1])


def test_paper_rule_table_and_properties():
    fis = paper_fuzzy_pid()
    table = {  # paper Table 2 (REFERENCE section 3): rows e, columns de High, Good, Low
        "High": ("BBB", "BMB", "BLB"),
        "Good": ("MBB", "MMM", "MML"),
        "Low": ("LBB", "LML", "LLL"),
    }
    got = {
        (r.if_["e"], r.if_["de"]): "".join(r.then[k] for k in ("kp", "kd", "ki"))
        for r in fis.spec.rules
    }
    want = {
        (e, de): c
        for e, row in table.items()
        for de, c in zip(("High", "Good", "Low"), row, strict=True)
    }
    assert got == want and len(RULE_TABLE) == 9
    assert fis.input_names == ("e", "de") and fis.output_names == ("kp", "kd", "ki")
    np.testing.assert_allclose(fis.evaluate(np.zeros((1, 2))), 0.5, atol=1e-12)
    # kp's consequent depends on e only (Table 2): where one de term has degree 1 the kp cuts
    # are the e degrees, so kp is the same; kp rises with e.
    e = np.linspace(-0.05, 0.05, 11)
    kp = [fis.evaluate(np.c_[e, np.full_like(e, de)])[:, 0] for de in (0.0, 0.5, -0.5, -3.0)]
    for k in kp[1:]:
        np.testing.assert_allclose(k, kp[0], atol=1e-12)
    assert np.all(np.diff(kp[0]) > 0)
    # scale factors stretch the universes
    big = paper_fuzzy_pid(e_range=0.1, de_range=2.0)
    pts = uniform_points(fis, 50, seed=3)
    np.testing.assert_allclose(big.evaluate(pts * [2.0, 4.0]), fis.evaluate(pts), atol=1e-12)
    with pytest.raises(ConfigError, match="e_range"):
        paper_fuzzy_pid(e_range=-1.0)


def test_export_builtin_and_eval_csv(tmp_path):
    path = export_builtin(tmp_path / "fis.json")
    fis = FuzzySystem.from_json(path)
    assert fis == paper_fuzzy_pid()
    pts = uniform_points(fis, 20, seed=8)
    pd.DataFrame({"de": pts[:, 1], "e": pts[:, 0], "t": np.arange(20)}).to_csv(
        tmp_path / "in.csv", index=False
    )
    eval_csv(path, tmp_path / "in.csv", tmp_path / "out.csv")
    out = pd.read_csv(tmp_path / "out.csv")
    assert list(out.columns) == ["e", "de", "kp", "kd", "ki"]
    np.testing.assert_array_equal(out[["e", "de"]].to_numpy(), pts)
    np.testing.assert_allclose(out[["kp", "kd", "ki"]].to_numpy(), fis.evaluate(pts), atol=1e-15)
    pd.DataFrame({"e": [0.0]}).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ConfigError, match=r"missing \['de'\]"):
        eval_csv(path, tmp_path / "bad.csv", tmp_path / "out2.csv")
    with pytest.raises(ConfigError, match="points_csv"):
        eval_csv(path, tmp_path / "nope.csv", tmp_path / "out2.csv")


def test_bench_smoke():
    r = bench_fuzzy(n=2000, n_skfuzzy=2)
    assert set(r) >= {"kernel_s", "skfuzzy_s", "ratio"}
    assert r["kernel_s"] > 0 and r["ratio"] == pytest.approx(r["skfuzzy_s"] / r["kernel_s"])
