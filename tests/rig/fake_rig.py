"""An in-process paced rig for runtime tests (no process, no socket)."""

from __future__ import annotations

import time

import numpy as np

from semiactive.rig import protocol as W
from semiactive.rig.backends import Backend
from semiactive.rig.config import RigConfig

CFG = RigConfig.load("paper-rig")


class FakeRig(Backend):
    """A paced rig in process: every read returns the next tick at once; writes are kept."""

    name = "fake"
    provides_truth = True

    def __init__(self, drop_every: int = 0) -> None:
        super().__init__()
        self.k = 0
        self.drop_every = drop_every  # every n-th sample never arrives (0: none)
        self.writes: list[tuple[float, int, int, int]] = []

    def _fill(self, chan, truth):
        t = self.k * CFG.period
        chan[:] = np.nan
        chan[:4] = [0.5 * np.sin(9 * t), 0.3 * np.cos(7 * t), 2 * np.sin(5 * t), 1.0 + 0.1 * t]
        truth[:] = 0.0
        truth[2] = 0.05 + 0.04 * np.sin(40 * t)  # body velocity: skyhook's output moves
        truth[3] = 0.0

    def start(self, period):
        self.k, self.seq = 0, 0
        self.arrival_ns = time.perf_counter_ns()

    def first_sample(self, chan, truth):
        self._fill(chan, truth)

    def read(self, chan, truth):
        self.k += 1
        gap = 0
        if self.drop_every and self.k % self.drop_every == 0:
            self.k += 1
            self.lost += 1
            gap = 1
        self.seq = self.k
        self.arrival_ns = time.perf_counter_ns()
        self.rig_state = W.RIG_ACTIVE
        self._fill(chan, truth)
        return gap

    def write(self, damper_cmd, valve, flags, host_state):
        self.writes.append((damper_cmd, valve, flags, host_state))
        if flags & W.CMD_STOP:
            self.rig_state = W.RIG_SAFE
