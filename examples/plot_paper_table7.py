"""
The paper's Table 7 from a quick study
======================================

The paper (IEEE Access 2022, Table 7) reports the RMS body acceleration of its three
controllers on 2 Hz sines of 4, 8 and 12 cm and on a random road. This example runs the
``--quick`` settings of the study for the paper's simulation car, rebuilds the study's
tables from the saved runs (:func:`semiactive.studies.report.build_report`) and puts ours
beside the paper's. When the docs are built, the study ran once before the gallery
(``docs/_ext/study_tables.py``) and this script reads the same folder; run alone it
simulates the runs itself, in one process (a few minutes), into a temporary folder.

The page "Reproducing the paper" discusses why the numbers differ.
"""

# %%
import os
import tempfile
from pathlib import Path

import pandas as pd

from semiactive.studies.paper import PAPER_CONTROLLERS, StudySettings, paper_study
from semiactive.studies.report import build_report
from semiactive.studies.runner import run_study

out = Path(os.environ.get("SEMIACTIVE_DOCS_STUDY") or tempfile.mkdtemp(prefix="study-"))
runs = [
    r
    for r in paper_study(StudySettings.quick())
    if r.vehicle == "paper-sim" and r.controller_key in PAPER_CONTROLLERS
]
if not os.environ.get("SEMIACTIVE_DOCS_STUDY"):
    # One process: a script run with multiprocessing would need a __main__ guard.
    stats = run_study(out, quick=True, runs=runs, progress=False, jobs=1)
    print(f"{stats['simulated']} runs simulated")
build_report(out)
t7 = pd.read_csv(out / "table7.csv")
t7 = t7[t7.controller.isin(PAPER_CONTROLLERS)]
print(
    t7[["road", "controller", "n", "ours_rms_body_acc", "paper_rms_body_acc"]].to_string(
        index=False, float_format=lambda x: f"{x:.4g}"
    )
)

# %%
# Ours and the paper's side by side (logarithmic axis: the ratio reaches two orders of
# magnitude on the 8 cm sine and the random road).
import matplotlib.pyplot as plt
import numpy as np

roads = list(dict.fromkeys(t7.road))
labels = {"passive": "Passive", "fuzzy-pid": "Fuzzy-PID", "fuzzy-de-pid": "Fuzzy-DE-PID"}
fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
w = 0.13
for j, c in enumerate(PAPER_CONTROLLERS):
    g = t7[t7.controller == c].set_index("road").loc[roads]
    x = np.arange(len(roads)) + (j - 1) * 2.2 * w
    ax.bar(x - w / 2, g.ours_rms_body_acc, w, label=f"ours, {labels[c]}", color=f"C{j}")
    ax.bar(
        x + w / 2,
        g.paper_rms_body_acc,
        w,
        label=f"paper, {labels[c]}",
        color=f"C{j}",
        alpha=0.4,
        hatch="//",
    )
ax.set(
    xticks=range(len(roads)), xticklabels=roads, yscale="log", ylabel="RMS body acceleration [m/s²]"
)
ax.legend(ncol=3, fontsize="small", loc="upper left")
plt.show()

# %%
# The improvement of Fuzzy-DE-PID (paper Table 8), ours and the paper's [%]:
t8 = pd.read_csv(out / "table8.csv")
print(t8.to_string(index=False, float_format=lambda x: f"{x:.1f}"))
