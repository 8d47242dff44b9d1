"""``semiactive sweep`` / ``compare`` / ``tune`` on the command line: one-line errors, dry run."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from semiactive.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, list(args))


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[base]\ndurration = 2.0\n", "base.durration"),
        ("[grid]\nseed = 3\n", "grid.seed"),
        (
            "[sample]\nn = 2\nseed = 1\n'vehicle.ms' = { relative = 2 }\n",
            "sample.vehicle.ms.relative",
        ),
    ],
)
def test_bad_study_is_one_line_error_exit_2(tmp_path, toml, needle):
    p = tmp_path / "s.toml"
    p.write_text(toml)
    r = invoke("sweep", str(p), "--out", str(tmp_path / "o"), "--dry-run")
    assert r.exit_code == 2
    lines = [x for x in r.output.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.output


def test_bad_options(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[base]\nduration = 2.0\n")
    r = invoke("sweep", str(p), "--out", str(tmp_path / "o"), "--scheduler", "udp://x")
    assert r.exit_code == 2 and "scheduler" in r.output
    r = invoke("sweep", str(p), "--out", str(tmp_path / "o"), "--workers", "0")
    assert r.exit_code == 2 and "workers" in r.output
    r = invoke("compare", str(tmp_path))
    assert r.exit_code == 2 and "runs.parquet" in r.output
    r = invoke("tune", "--out", str(tmp_path / "x.json"))
    assert r.exit_code == 2 and "toml" in r.output


def test_shipped_studies_validate_and_dry_run(tmp_path):
    studies = sorted((ROOT / "studies").glob("*.toml"))
    if not studies:
        pytest.skip("no studies/ folder beside the package (installed package)")
    for s in studies:
        r = invoke("sweep", str(s), "--out", str(tmp_path / "o"), "--dry-run", "--json")
        assert r.exit_code == 0, r.output
    full = invoke("sweep", str(ROOT / "studies" / "online-de.toml"), "--out", str(tmp_path),
                  "--dry-run")  # fmt: skip
    # 3 roads x 10 seeds x (8 controllers + 2 DE objectives x 7 model variants
    # + the car-sensor arm: 4 controllers)
    assert full.output.startswith(f"{3 * 10 * (8 + 2 * 7 + 4)} runs")


def test_slurm_dry_run_prints_the_job_script(tmp_path):
    pytest.importorskip("dask_jobqueue")
    p = tmp_path / "s.toml"
    p.write_text('[base]\nduration = 2.0\nsettle = 1.0\n[slurm]\nqueue = "normal"\n')
    r = invoke("sweep", str(p), "--out", str(tmp_path / "o"), "--scheduler", "slurm", "--dry-run")
    assert r.exit_code == 0, r.output
    assert "#SBATCH -p normal" in r.output and "distributed.cli.dask_worker" in r.output
