"""Paired comparison statistics against closed forms, scipy and statsmodels."""

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from semiactive.base.errors import ConfigError
from semiactive.studies.compare import compare, holm, paired_stats, rank_biserial, write_compare


def test_holm_against_hand_computation_and_statsmodels():
    p = np.array([0.01, 0.04, 0.03, 0.005])
    # Sorted: 0.005*4=0.02, 0.01*3=0.03, 0.03*2=0.06, 0.04*1=0.04 -> running max 0.06.
    np.testing.assert_allclose(holm(p), [0.03, 0.06, 0.06, 0.02])
    multitest = pytest.importorskip("statsmodels.stats.multitest")
    rng = np.random.default_rng(3)
    q = rng.uniform(0, 0.2, 25)
    np.testing.assert_allclose(holm(q), multitest.multipletests(q, method="holm")[1])
    r = holm(np.array([0.01, np.nan, 0.02]))
    assert math.isnan(r[1]) and r[0] == pytest.approx(0.02) and r[2] == pytest.approx(0.02)


def test_paired_t_and_effect_size_closed_forms():
    rng = np.random.default_rng(1)
    b = rng.normal(1.0, 0.1, 12)
    d_true = rng.normal(-0.05, 0.03, 12)
    a = b + d_true
    s = paired_stats(a, b, n_resamples=999)
    d = a - b
    t = d.mean() / (d.std(ddof=1) / math.sqrt(d.size))
    assert s["p_t"] == pytest.approx(2 * stats.t.sf(abs(t), d.size - 1), rel=1e-10)
    assert s["cohen_dz"] == pytest.approx(d.mean() / d.std(ddof=1))
    assert s["mean_diff"] == pytest.approx(d.mean())
    assert s["rel_diff_pct"] == pytest.approx(100 * d.mean() / b.mean())


def test_wilcoxon_exact_and_rank_biserial_closed_forms():
    # Five positive differences of distinct sizes: exact two-sided p = 2 / 2^5.
    b = np.zeros(5)
    a = np.array([0.1, 0.3, 0.2, 0.5, 0.4])
    s = paired_stats(a, b, n_resamples=999)
    assert s["p_wilcoxon"] == pytest.approx(2 / 32)
    assert s["rank_biserial"] == 1.0
    # Ranks 1..4 of |d|, the smallest negative: W+ = 9, W- = 1 -> r = 0.8.
    assert rank_biserial(np.array([-1.0, 2.0, 3.0, 4.0])) == pytest.approx(0.8)


def test_bootstrap_ci_is_seeded_and_close_to_the_t_interval_for_normal_data():
    rng = np.random.default_rng(5)
    b = rng.normal(2.0, 0.2, 400)
    a = b + rng.normal(0.1, 0.05, 400)
    s1 = paired_stats(a, b, seed=11)
    s2 = paired_stats(a, b, seed=11)
    assert (s1["ci_low"], s1["ci_high"]) == (s2["ci_low"], s2["ci_high"])
    d = a - b
    half = stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size)
    assert s1["ci_low"] == pytest.approx(d.mean() - half, abs=0.15 * half)
    assert s1["ci_high"] == pytest.approx(d.mean() + half, abs=0.15 * half)


def _synthetic(shuffle: bool = True) -> pd.DataFrame:
    rng = np.random.default_rng(2)
    rows = []
    for road in ("C", "D"):
        for seed in range(1, 9):
            level = {"C": 1.0, "D": 2.0}[road] * (1 + 0.1 * rng.standard_normal())
            for ctrl, eff in (("passive", 0.0), ("good", -0.1), ("same", 0.0)):
                noise = 0.01 * rng.standard_normal() if ctrl != "passive" else 0.0
                rows.append({"run_id": f"{road}{seed}{ctrl}", "road": road, "seed": seed,
                             "duration": 10.0, "controller": ctrl, "controller_spec": ctrl,
                             "source_hash": "git:x", "error": None,
                             "rms_body_acc": level * (1 + eff) + noise})  # fmt: skip
    rows.append({**rows[-1], "run_id": "failed", "seed": 99, "error": "SimulationDiverged: x",
                 "rms_body_acc": np.nan})  # fmt: skip
    df = pd.DataFrame(rows)
    return df.sample(frac=1.0, random_state=0) if shuffle else df


def test_compare_pairs_by_road_and_seed_and_counts_failures():
    df = _synthetic()
    t = compare(df, "passive", ["rms_body_acc"], seed=0).set_index("arm")
    assert t.loc["good", "n"] == 16 and t.loc["same", "failed"] == 1
    assert t.loc["good", "rel_diff_pct"] == pytest.approx(-10.0, abs=1.0)
    assert t.loc["good", "ci_high"] < 0 and t.loc["good", "p_t_holm"] < 1e-6
    assert t.loc["same", "p_t_holm"] > 0.01
    # The same numbers as pairing by hand.
    base = df[df.controller == "passive"].set_index(["road", "seed"]).rms_body_acc
    good = df[df.controller == "good"].set_index(["road", "seed"]).rms_body_acc
    d = (good - base.loc[good.index]).to_numpy()
    assert t.loc["good", "mean_diff"] == pytest.approx(d.mean())
    with pytest.raises(ConfigError, match="baseline"):
        compare(df, "nobody", ["rms_body_acc"])
    with pytest.raises(ConfigError, match="metric"):
        compare(df, "passive", ["nonsense"])


def test_write_compare_files(tmp_path):
    _synthetic(shuffle=False).to_parquet(tmp_path / "runs.parquet")
    res = write_compare(tmp_path, "passive", ["rms_body_acc"])
    names = sorted(p.name for p in res["files"])
    assert names == ["compare.csv", "compare.md", "rms_body_acc.png"]
    assert "| good | rms_body_acc |" in (tmp_path / "compare" / "compare.md").read_text()
    back = pd.read_csv(tmp_path / "compare" / "compare.csv")
    assert set(back.arm) == {"good", "same"}


def test_compare_md_names_the_rows_relative_to_the_study_folder(tmp_path):
    study = tmp_path / "my-study"
    study.mkdir()
    _synthetic(shuffle=False).to_parquet(study / "runs.parquet")
    heads = {}
    for label, out in [("default", None), ("in-folder", study), ("elsewhere", tmp_path / "x")]:
        write_compare(study, "passive", ["rms_body_acc"], out=out)
        dest = study / "compare" if out is None else out
        heads[label] = (dest / "compare.md").read_text().splitlines()[2]
    assert "rows of `../runs.parquet`;" in heads["default"]
    assert "rows of `runs.parquet`;" in heads["in-folder"]
    assert "rows of `runs.parquet` of the study folder `my-study`;" in heads["elsewhere"]
    for h in heads.values():
        assert str(tmp_path) not in h and "/" + tmp_path.name not in h


def test_committed_comparison_names_no_machine_path():
    root = Path(__file__).resolve().parents[2] / "studies" / "results"
    files = [p for p in root.rglob("*") if p.suffix in {".md", ".csv", ".json", ".toml"}]
    assert any(p.name == "compare.md" for p in files)
    for p in files:
        text = p.read_text(encoding="utf-8")
        assert not re.search(r"`/|[A-Za-z]:\\|/work/|/home/|/tmp/", text), p


def test_split_by_road_pairs_within_each_road():
    df = _synthetic()
    t = compare(df, "passive", ["rms_body_acc"], split="road")
    assert sorted(set(t.split)) == ["road=C", "road=D"]
    assert (t.n == 8).all() and len(t) == 4
    c = t[(t.split == "road=C") & (t.arm == "good")].iloc[0]
    sub = df[df.road == "C"]
    base = sub[sub.controller == "passive"].set_index("seed").rms_body_acc
    good = sub[sub.controller == "good"].set_index("seed").rms_body_acc
    assert c.mean_diff == pytest.approx((good - base.loc[good.index]).mean())
    with pytest.raises(ConfigError, match="split"):
        compare(df, "passive", ["rms_body_acc"], split="rms_body_acc")
