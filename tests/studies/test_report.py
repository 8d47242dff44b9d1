"""Figures and report of a study, built from a tiny synthetic study of short runs."""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest

from semiactive.base.errors import SemiactiveError
from semiactive.simulation.config import SimulationConfig
from semiactive.studies.figures import (
    CONTROLLER_COLORS,
    FIGURE_NAMES,
    controller_color,
    make_figures,
)
from semiactive.studies.paper import PHYSICAL_VEHICLE, ROADS, RunSpec, controllers
from semiactive.studies.report import build_report, simulate_command
from semiactive.studies.runner import run_study

PNG = b"\x89PNG\r\n\x1a\n"
# Short DE (small population, two generations) keeps the fixture fast.
DE_SPEC = "fuzzy-de-pid:pop=8,max_gen=2"


def _specs() -> list[RunSpec]:
    ctrls = {"passive": "passive", "fuzzy-pid": controllers()["fuzzy-pid"],
             "fuzzy-de-pid": DE_SPEC, "skyhook": "skyhook"}  # fmt: skip
    runs = []
    for road, seeds in (("sine-4cm", (1,)), ("random-9cm", (1, 2))):
        for key, spec in ctrls.items():
            for seed in seeds:
                runs.append(RunSpec("paper-sim", road, ROADS[road][0], key, spec, seed, 2.0, 1.0))
    runs.append(RunSpec("paper-rig", "sine-4cm", ROADS["sine-4cm"][0], "passive", "passive", 1,
                        2.0, 1.0))  # fmt: skip
    # Flags: the 12 cm sine drives the linear car beyond its +-0.1 m and lifts the wheel;
    # the physical car (lift-off, stops) runs beside it.
    for veh, road in (("paper-sim", "sine-12cm"), (PHYSICAL_VEHICLE, "sine-12cm"),
                      (PHYSICAL_VEHICLE, "sine-4cm")):  # fmt: skip
        runs.append(RunSpec(veh, road, ROADS[road][0], "passive", "passive", 1, 2.0, 1.0))
    return runs


@pytest.fixture(scope="session")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("study")
    run_study(out, runs=_specs(), jobs=1, progress=False)
    return out


def _forbid_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("the report must not simulate")

    import semiactive.simulation as sim
    import semiactive.simulation.closed_loop as cl

    for mod in (cl, sim):
        monkeypatch.setattr(mod, "run", boom)
        monkeypatch.setattr(mod, "simulate", boom)


@pytest.fixture(scope="session")
def built(study: Path) -> tuple[Path, Path]:
    # Built with the simulator disabled: rebuilding from the saved runs never simulates.
    with pytest.MonkeyPatch.context() as mp:
        _forbid_simulation(mp)
        return build_report(study)


def test_report_and_every_figure_written(study: Path, built: tuple[Path, Path]) -> None:
    md, page = built
    assert md == study / "report.md" and page == study / "report.html"
    assert md.stat().st_size > 0 and page.stat().st_size > 0
    for name in FIGURE_NAMES:
        data = (study / "figures" / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 2000, name
    for csv in ("table7.csv", "table8.csv", "all_controllers.csv", "paired_tests.csv"):
        assert (study / csv).is_file()


def test_tables_mat_holds_every_csv_table(study: Path, built: tuple[Path, Path]) -> None:
    import numpy as np
    import pandas as pd

    from semiactive.io.matlab import read_mat_tables

    mat = read_mat_tables(study / "tables.mat")
    csvs = sorted(p.stem for p in study.glob("*.csv"))
    assert sorted(mat) == csvs and "table7" in csvs and "runs" in csvs
    for name in csvs:
        want, got = pd.read_csv(study / f"{name}.csv"), mat[name]
        assert list(got.columns) == list(want.columns) and len(got) == len(want), name
        for c in want.columns:
            if want[c].dtype.kind in "fiu":  # the csv's decimals are exact (shortest repr)
                np.testing.assert_array_equal(got[c].to_numpy(float), want[c].to_numpy(float))
            else:
                text = [("" if isinstance(v, float) and np.isnan(v) else str(v)) for v in got[c]]
                ref = ["" if pd.isna(v) else str(v) for v in want[c]]
                assert text == ref, (name, c)


def test_html_is_self_contained(study: Path, built: tuple[Path, Path]) -> None:
    text = built[1].read_text(encoding="utf-8")
    assert text.count('src="data:image/png;base64,') == len(FIGURE_NAMES)
    assert not re.search(r"https?://", text)
    assert "<link" not in text and "<script" not in text
    assert re.search(r"<img[^>]+src=\"(?!data:)", text) is None


def test_markdown_has_paper_values_beside_ours(study: Path, built: tuple[Path, Path]) -> None:
    md = built[0].read_text(encoding="utf-8")
    row = next(ln for ln in md.splitlines() if ln.startswith("| sine-4cm | Passive |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    ours, paper, ratio = float(cells[2]), float(cells[5]), float(cells[6])
    assert paper == 0.3244
    assert ratio == pytest.approx(ours / paper, abs=0.06)
    assert "0.2539" in md and "0.3223" in md
    for section in ("## Setup", "## Tables", "## Figures", "## What differs from the paper",
                    "## How to rerun each number"):  # fmt: skip
        assert section in md
    # Parameters come from the runs' resolved configuration.
    assert "| paper-sim | 290 | 60 | 16200 | 191000 | 2500 |" in md
    assert "| alpha_b | 69500 | N/(m V) |" in md
    assert "ROS2" in md and "semiactive reproduce" in md
    # The verdict is written from the numbers, with the paired test's p-value.
    assert re.search(r"`random-9cm`: Fuzzy-DE-PID (lowers|raises) .* t-test p = ", md)
    for name in FIGURE_NAMES:
        assert f"(figures/{name})" in md


def _md_row(lines: list[str], section: str, prefix: str) -> list[str]:
    """Cells of the first table row starting with ``prefix`` after the heading ``section``."""
    i = next(k for k, ln in enumerate(lines) if ln.startswith(section))
    row = next(ln for ln in lines[i:] if ln.startswith(prefix))
    return [c.strip() for c in row.strip().strip("|").split("|")]


def test_table7_rows_flag_travel_and_lift_off(study: Path, built: tuple[Path, Path]) -> None:
    import pandas as pd

    lines = built[0].read_text(encoding="utf-8").splitlines()
    t7 = "### Table 7"
    ok = _md_row(lines, t7, "| sine-4cm | Passive |")
    big = _md_row(lines, t7, "| sine-12cm | Passive |")
    # Last two cells: peak travel [mm] and flags, read from the runs' own metrics.
    csv = pd.read_csv(study / "table7.csv").set_index(["road", "controller"])
    for cells, road in ((ok, "sine-4cm"), (big, "sine-12cm")):
        r = csv.loc[(road, "passive")]
        assert float(cells[-2]) == pytest.approx(r.peak_susp_travel * 1e3, abs=0.06)
    assert float(big[-2]) > 100.0 > float(ok[-2])  # the paper-sim stroke: +-0.1 m
    assert big[-1] == "T L" and bool(csv.loc[("sine-12cm", "passive")].stroke_exceeded)
    assert ok[-1] == "" and not bool(csv.loc[("sine-4cm", "passive")].stroke_exceeded)
    # The physical block: the same rows on the car with lift-off and stops.
    phys = "### Physical car"
    assert any(ln.startswith(phys) for ln in lines)
    p12 = _md_row(lines, phys, "| sine-12cm | Passive |")
    p4 = _md_row(lines, phys, "| sine-4cm | Passive |")
    assert "L" in p12[-1].split() and p4[-1] == ""
    assert (study / "table7_physical.csv").is_file()
    # Each flagged table explains its markers with the vehicle's travel limit.
    text = "\n".join(lines)
    assert "Flags: **T** the peak suspension travel exceeds the travel limit ±100 mm" in text


def test_header_reports_the_sub_step_cap(study: Path, built: tuple[Path, Path]) -> None:
    import pandas as pd

    from semiactive.studies.report import _capped_note

    assert "no integration step of any run hit `MAX_SPLIT`" in built[0].read_text(encoding="utf-8")
    df = pd.DataFrame({"file": ["a.h5", "b.h5"], "capped_steps": [0, 7]})
    note = _capped_note(df)
    assert "1 run had integration steps at `MAX_SPLIT`" in note and "`b` (7)" in note
    assert "not recorded" in _capped_note(pd.DataFrame({"file": ["a.h5"]}))


def test_rebuild_does_not_simulate(monkeypatch: pytest.MonkeyPatch) -> None:
    # `built` ran build_report with these patches; check that they do disable simulation.
    _forbid_simulation(monkeypatch)
    from semiactive.simulation import closed_loop

    with pytest.raises(AssertionError, match="must not simulate"):
        closed_loop.run(_specs()[0].config())


def test_missing_runs_degrade_gracefully(
    study: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "partial"
    (out / "runs").mkdir(parents=True)
    for f in (study / "runs").glob("*.h5"):
        if "__fuzzy-de-pid__" not in f.name and "paper-rig" not in f.name:
            shutil.copy2(f, out / "runs" / f.name)
    shutil.copy2(study / "study.json", out / "study.json")
    (out / "figures").mkdir()
    (out / "figures" / "de_gains.png").write_bytes(b"stale")
    _forbid_simulation(monkeypatch)
    md, page = build_report(out)
    text = md.read_text(encoding="utf-8")
    for name in ("de_gains.png", "de_improved.png", "de_generations.png", "rms_bar_rig.png"):
        assert f"(`{name}`) not drawn" in text
        assert not (out / "figures" / name).exists()
    assert (out / "figures" / "fig18_susp_travel_time.png").read_bytes().startswith(PNG)
    assert "Missing runs (" in text
    assert "cannot be answered" in text
    assert page.read_text(encoding="utf-8").count("data:image/png;base64,") == len(FIGURE_NAMES) - 4


def test_empty_folder_is_a_user_error(tmp_path: Path) -> None:
    with pytest.raises(SemiactiveError, match="no run results"):
        build_report(tmp_path)
    with pytest.raises(FileNotFoundError):
        make_figures(tmp_path)


def test_simulate_command_rebuilds_the_run_config() -> None:
    spec = _specs()[3]
    args = shlex.split(simulate_command(spec, out="x.h5"))
    assert args[:2] == ["semiactive", "simulate"] and args[-2:] == ["--out", "x.h5"]
    opts = dict(zip(args[2:-2:2], args[3:-2:2], strict=True))
    cfg = SimulationConfig.build(
        vehicle=opts["--vehicle"], damper=opts["--damper"], controller=opts["--controller"],
        road=opts["--road"], duration=float(opts["--duration"]),
        settle=float(opts["--settle"]), seed=int(opts["--seed"]),
    )  # fmt: skip
    assert cfg.model_dump() == spec.config().model_dump()


def test_controller_colours_are_fixed_and_distinct() -> None:
    assert len(set(CONTROLLER_COLORS.values())) == len(CONTROLLER_COLORS)
    assert set(controllers()) <= set(CONTROLLER_COLORS)
    assert controller_color("fuzzy-de-pid") == CONTROLLER_COLORS["fuzzy-de-pid"]
    assert controller_color("my-law") == controller_color("my-law")
