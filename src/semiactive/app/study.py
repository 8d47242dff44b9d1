"""The study view's job: ``semiactive reproduce --quick`` in a child process, with progress.

The study is the CLI's own command (same entry point, same code); its progress is read from
the study folder it writes (``study.json`` lists the runs, ``runs/`` holds the finished ones).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any


class StudyJob:
    """One ``semiactive reproduce`` child process writing into ``folder``.

    Parameters
    ----------
    folder : Path
        Study folder (inside the results folder).
    quick : bool
        ``--quick`` (the one-minute study).
    jobs : int
        Worker processes of the study (``--jobs``).
    """

    def __init__(self, folder: Path, quick: bool = True, jobs: int = 1) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.log_path = self.folder / "panel-study.log"
        cmd = [sys.executable, "-m", "semiactive", "reproduce", "--out", str(self.folder),
               "--jobs", str(int(jobs))] + (["--quick"] if quick else [])  # fmt: skip
        self._log = open(self.log_path, "wb")  # noqa: SIM115 - closed in poll()
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL)  # fmt: skip
        self.cmd = cmd

    @property
    def state(self) -> str:
        """``running``, ``done``, ``failed`` or ``stopped``."""
        rc = self.proc.poll()
        if rc is None:
            return "running"
        if not self._log.closed:
            self._log.close()
        if rc == 0:
            return "done"
        return "stopped" if rc < 0 else "failed"

    def progress(self) -> tuple[int, int]:
        """(finished runs, planned runs) of the study folder (0, 0 before it is planned)."""
        try:
            total = len(json.loads((self.folder / "study.json").read_text())["runs"])
        except (OSError, ValueError, KeyError):
            return 0, 0
        runs = self.folder / "runs"
        done = sum(1 for _ in runs.glob("*.h5")) if runs.is_dir() else 0
        return min(done, total), total

    def report(self) -> Path | None:
        """``report.html`` once the study has finished successfully."""
        p = self.folder / "report.html"
        return p if self.state == "done" and p.is_file() else None

    def tail(self, n: int = 20) -> str:
        """Last ``n`` lines of the study's output."""
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""

    def stop(self) -> None:
        """Terminate the study process (finished runs stay; a new start resumes)."""
        if self.proc.poll() is None:
            self.proc.terminate()

    def info(self) -> dict[str, Any]:
        """JSON state."""
        done, total = self.progress()
        rep = self.report()
        return {"state": self.state, "done": done, "total": total, "folder": str(self.folder),
                "report": str(rep) if rep else None}  # fmt: skip
