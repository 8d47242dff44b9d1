"""Run a short paper study at build time and write its tables as Markdown (Sphinx extension).

"Reproducing the paper" must show numbers from a study run, never numbers typed by hand.
At ``builder-inited`` this extension runs (or resumes: saved runs are reused) the
``--quick`` settings of :mod:`semiactive.studies.paper` restricted to the paper's
simulation vehicle and :data:`CONTROLLERS`, rebuilds the study report from the saved runs
(:func:`semiactive.studies.report.build_report`) and writes Markdown fragments under
``docs/_generated/`` that ``reproducing.md`` includes:

* ``table7.md`` and ``table8.md``: ours beside the paper's Tables 7 and 8;
* ``de_stats.md``: what the online DE did per road;
* ``differences.md``: the report's section "What differs from the paper and why", verbatim;
* ``study_info.md``: settings, number of runs, versions, the command that reruns it.

The study folder is ``docs/_build/study-<digest of the package sources>`` (override with
``SEMIACTIVE_DOCS_STUDY``), so a local rebuild reuses runs of unchanged code only; the
gallery example ``plot_paper_table7.py`` reads the same folder through that variable, so the
study is simulated once per build.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

#: Controllers of the build-time study: the paper's three, skyhook, DE on the acceleration.
CONTROLLERS = ("passive", "fuzzy-pid", "fuzzy-de-pid", "fuzzy-de-pid-acc", "skyhook")
VEHICLE = "paper-sim"
#: Study figures copied next to the fragments (shown by "Reproducing the paper").
FIGURES = ("rms_bar.png", "fig18_susp_travel_time.png", "de_improved.png", "de_gains.png")
ENV = "SEMIACTIVE_DOCS_STUDY"


def source_digest() -> str:
    """SHA-256 (12 hex digits) of the installed package's Python sources.

    Saved runs are reused only by a build of the same code: the default study folder is
    named after this digest, so editing the simulation code starts a fresh study.
    """
    import hashlib

    import semiactive

    h = hashlib.sha256()
    root = Path(semiactive.__file__).resolve().parent
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def study_dir(srcdir: Path) -> Path:
    """Folder of the study: ``$SEMIACTIVE_DOCS_STUDY`` or ``docs/_build/study-<digest>``."""
    default = Path(srcdir) / "_build" / f"study-{source_digest()}"
    return Path(os.environ.get(ENV) or default).resolve()


def study_runs() -> list[Any]:
    """The run list: quick settings, paper-sim, :data:`CONTROLLERS`, every study road."""
    from semiactive.studies.paper import StudySettings, paper_study

    return [
        r
        for r in paper_study(StudySettings.quick())
        if r.vehicle == VEHICLE and r.controller_key in CONTROLLERS
    ]


def _g(x: Any, digits: int = 4) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "–"
    return f"{v:.{digits}g}" if math.isfinite(v) else "–"


def _pct(x: Any) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "–"
    return f"{v:.1f}" if math.isfinite(v) else "–"


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out) + "\n"


LABELS = {
    "passive": "Passive",
    "fuzzy-pid": "Fuzzy-PID",
    "fuzzy-de-pid": "Fuzzy-DE-PID",
    "skyhook": "Skyhook",
}


def write_fragments(out: Path, dest: Path) -> list[Path]:
    """Write the Markdown fragments of the study in ``out`` to ``dest``; return their paths."""
    import pandas as pd

    dest.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []

    def put(name: str, text: str) -> None:
        p = dest / name
        if not p.exists() or p.read_text(encoding="utf-8") != text:
            p.write_text(text, encoding="utf-8")
        files.append(p)

    t7 = pd.read_csv(out / "table7.csv")
    rows = []
    for r in t7.itertuples():
        ratio = r.ours_rms_body_acc / r.paper_rms_body_acc if r.paper_rms_body_acc else math.nan
        ci = (
            f"[{_g(r.ours_ci95_low)}, {_g(r.ours_ci95_high)}]"
            if math.isfinite(r.ours_ci95_low)
            else "–"
        )
        rows.append([r.road, LABELS.get(r.controller, r.controller), _g(r.ours_rms_body_acc), ci,
                     str(int(r.n)), _g(r.paper_rms_body_acc), _g(ratio, 3)])  # fmt: skip
        if "marks" in t7:  # studies made since the row flags (T: travel > stroke, L: lift-off)
            rows[-1].append(str(r.marks) if isinstance(r.marks, str) else "")
    head = ["road", "controller", "ours [m/s²]", "95 % CI (seeds)", "runs", "paper [m/s²]",
            "ours / paper"]  # fmt: skip
    if "marks" in t7:
        head.append("flags (T: travel > stroke, L: lift-off)")
    put("table7.md", _md_table(head, rows))

    t8 = pd.read_csv(out / "table8.csv")
    rows = [[r.road, _pct(r.ours_vs_fuzzy_pid_pct), _pct(r.paper_vs_fuzzy_pid_pct),
             _pct(r.ours_vs_passive_pct), _pct(r.paper_vs_passive_pct)] for r in t8.itertuples()]  # fmt: skip
    put("table8.md", _md_table(["road", "ours vs Fuzzy-PID [%]", "paper vs Fuzzy-PID [%]",
                                "ours vs passive [%]", "paper vs passive [%]"], rows))  # fmt: skip

    runs = pd.read_csv(out / "runs.csv")
    de = runs[runs.controller_key == "fuzzy-de-pid"]
    rows = []
    cols = ["de_improved_fraction", "de_generations_mean", "de_evaluations_mean",
            "de_fallback_fraction"]  # fmt: skip
    if not de.empty and all(c in de for c in cols):
        from semiactive.studies.paper import ROADS

        for road in [k for k in ROADS if k in set(de.road_key)]:
            g = de[de.road_key == road]
            rows.append([road, str(len(g)), _pct(100 * g[cols[0]].mean()), _g(g[cols[1]].mean(), 3),
                         _g(g[cols[2]].mean(), 3), _pct(100 * g[cols[3]].mean())])  # fmt: skip
    put("de_stats.md", _md_table(["road", "runs", "steps improved by DE [%]",
                                  "generations per step", "rollouts per step",
                                  "steps falling back to the fuzzy gains [%]"], rows)
        if rows else "*(no Fuzzy-DE-PID runs with DE statistics)*\n")  # fmt: skip

    report = (out / "report.md").read_text(encoding="utf-8")
    differences = _section(report, "What differs from the paper and why")
    put("differences.md", differences)
    put(
        "de_verdict.md",
        _section(differences, "Does Fuzzy-DE-PID improve on Fuzzy-PID in our runs?", "###"),
    )
    put(
        "acc_objective.md",
        _section(differences, "Beyond the paper: online DE on the body acceleration", "###"),
    )
    from semiactive.studies.figures import CAPTIONS

    figs = []
    for name in FIGURES:
        src = out / "figures" / name
        if src.is_file():
            data = src.read_bytes()
            dst = dest / name
            if not dst.exists() or dst.read_bytes() != data:
                dst.write_bytes(data)
            files.append(dst)
            figs.append(
                f"```{{figure}} /_generated/{name}\n:width: 100%\n\n{CAPTIONS.get(name, name)}\n```\n"
            )
    put("figures.md", "\n".join(figs) if figs else "*(no study figures)*\n")

    study = json.loads((out / "study.json").read_text(encoding="utf-8"))
    v = study.get("versions", {})
    s = study.get("settings", {})
    info = [
        f"- runs: {len(runs)} ({VEHICLE}; controllers {', '.join(CONTROLLERS)}; roads "
        f"{', '.join(r for r in _road_order() if r in set(runs.road_key))})",
        f"- settings (the `--quick` study): {s.get('seeds')} seeds per random road, sines "
        f"{s.get('sine_duration'):g} s with {s.get('sine_settle'):g} s settling, random roads "
        f"{s.get('random_duration'):g} s with {s.get('random_settle'):g} s settling",
        "- versions recorded in the study: " + ", ".join(f"{k} {val}" for k, val in v.items()),
    ]
    put("study_info.md", "\n".join(info) + "\n")
    return files


def _road_order() -> list[str]:
    from semiactive.studies.paper import ROADS

    return list(ROADS)


def _section(md: str, title: str, level: str = "##") -> str:
    """The section ``title`` (heading ``level``) of a Markdown text, without its heading."""
    lines = md.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.strip() == f"{level} {title}"), None)
    if start is None:
        return f"*(the report has no section '{title}')*\n"
    body = []
    for ln in lines[start + 1 :]:
        hashes = ln.split(" ", 1)[0]
        if ln.startswith("#") and set(hashes) == {"#"} and len(hashes) <= len(level):
            break
        body.append(ln)
    return "\n".join(body).strip() + "\n"


def run(srcdir: Path, log: Any = None) -> Path:
    """Run (or resume) the build-time study and write the fragments; return the study folder."""
    from semiactive.studies.report import build_report
    from semiactive.studies.runner import run_study

    out = study_dir(srcdir)
    stats = run_study(out, quick=True, runs=study_runs(), progress=False)
    if log is not None:
        log.info(
            f"study for the docs: {stats['simulated']} runs simulated, {stats['skipped']} reused "
            f"({out})"
        )
    build_report(out)
    write_fragments(out, Path(srcdir) / "_generated")
    os.environ[ENV] = str(out)  # the gallery example reads the same study
    return out


def _builder_inited(app: Any) -> None:
    from sphinx.util import logging

    run(Path(app.srcdir), logging.getLogger(__name__))


def setup(app: Any) -> dict[str, Any]:
    """Register the hook; it runs before sphinx-gallery executes the examples."""
    app.connect("builder-inited", _builder_inited, priority=300)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
