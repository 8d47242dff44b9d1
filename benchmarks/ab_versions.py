"""Same-minute speed comparison of two (or more) source versions of one run.

Timings on a shared VM swing by up to 2x within minutes, so versions timed minutes apart
cannot be compared.  This script exports each git revision's ``src/semiactive`` into a
temporary folder under a package name of its own, imports them all into ONE process and
alternates a 10 s MR quarter-car run (``paper-sim``, ``spencer1997``, 1 V, 4 cm 2 Hz sine)
between them, round after round; it prints the best and the first quartile of each.

    python benchmarks/ab_versions.py 6f38ec5 HEAD            # 60 rounds
    python benchmarks/ab_versions.py 6f38ec5 HEAD --rounds 20

Each version compiles into its own numba cache folder the first time (a minute each).
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN = dict(vehicle="paper-sim", damper="spencer1997", controller="constant:voltage=1.0",
           road="sine:amplitude=0.04,frequency=2", duration=10.0)  # fmt: skip


def export(rev: str, name: str, dest: Path) -> None:
    """Write ``rev``'s ``src/semiactive`` to ``dest/name`` with every import renamed."""
    blob = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src/semiactive"],
                          check=True, capture_output=True).stdout  # fmt: skip
    with tarfile.open(fileobj=BytesIO(blob)) as tar:
        for m in tar.getmembers():
            if not m.isfile() or "__pycache__" in m.name:
                continue
            rel = Path(m.name).relative_to("src/semiactive")
            text = tar.extractfile(m).read()
            if rel.suffix == ".py":
                text = re.sub(rb"\bsemiactive(?=[.\s])", name.encode(), text)
            out = dest / name / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("revs", nargs="+", help="git revisions (e.g. 6f38ec5 HEAD)")
    ap.add_argument("--rounds", type=int, default=60)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="ab_versions_"))
    sys.path.insert(0, str(tmp))
    runs = {}
    for i, rev in enumerate(args.revs):
        name = f"sa_v{i}"
        export(rev, name, tmp)
        simulate = importlib.import_module(f"{name}.simulation").simulate
        simulate(**RUN)  # compile / warm
        runs[rev] = simulate
    times: dict[str, list[float]] = {rev: [] for rev in runs}
    for _ in range(args.rounds):
        for rev, simulate in runs.items():
            t0 = time.perf_counter()
            simulate(**RUN)
            times[rev].append(time.perf_counter() - t0)
    for rev, ts in times.items():
        ts.sort()
        best, q1 = ts[0], ts[len(ts) // 4]
        print(f"{rev:>12}: best {best * 1e3:.3f} ms ({10.0 / best:.0f}x real time), "
              f"first quartile {q1 * 1e3:.3f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
