"""The paper's simulation study as data: which runs, with which settings.

Controllers: the paper's three (passive, Fuzzy-PID, Fuzzy-DE-PID), the classical
baselines (skyhook, groundhook, hybrid, MR damper at 0 V and at v_max) and, beyond the paper,
Fuzzy-DE-PID with DE minimising the body acceleration instead of the body displacement.  Roads: 2 Hz sines
of 4, 8 and 12 cm (the paper's Table 7 rows), the paper's random road (9 cm; its definition is
ours, see :class:`semiactive.roads.RandomRoad`) and ISO 8608 class C at 20 m/s.  Random roads
run over several seeds.  The paper's tables use the ``ideal`` sensor set (the controller reads
the true state); a separate block (:func:`sensing_block`) reruns five controllers with the
``car`` sensor set on the random roads.  Vehicles: ``paper-sim`` (Table 3) and ``paper-rig`` (Table 5), both
with the ``paper`` damper (no model parameters of the rig's Lord RD-8041-1 are published).
Both are the paper's linear car (the tyre can pull, no stops), so Tables 7/8 compare like
with like; the physical block (:func:`physical_block`) runs the rows of Tables 7/8 again on
``paper-sim-physical`` (``paper-sim:contact=unilateral,stops=progressive``: the wheel lifts
off, progressive stops at +-0.1 m), and the report flags every row whose peak travel exceeds
the stroke or whose wheel lifts off.

The Fuzzy-PID gain ranges were tuned once, by :func:`semiactive.studies.tuning.tune_fuzzy_pid`
on ISO 8608 class D at 15 m/s (a road that is in none of the tables), and are fixed here; the
same ranges serve Fuzzy-DE-PID.  Nothing is tuned to the paper's numbers.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from semiactive.simulation.config import SimulationConfig

# Result of `semiactive tune` (semiactive.studies.tuning; rerun to reproduce): on ISO 8608
# class D at 15 m/s the normalised compromise J fell from 0.999 (default ranges) to 0.983,
# 240 evaluations, 57 s on 2 cores.
TUNED_RANGES: dict[str, tuple[float, float]] = {
    "kp": (0.0, 17_700.0),
    "ki": (0.0, 18_900.0),
    "kd": (0.0, 9_050.0),
}


def _ranges_spec(ranges: dict[str, tuple[float, float]]) -> str:
    return ",".join(f"{g}_min={lo:g},{g}_max={hi:g}" for g, (lo, hi) in ranges.items())


def controllers(ranges: dict[str, tuple[float, float]] | None = None) -> dict[str, str]:
    """Controller key -> spec of the study (paper's three first, then baselines)."""
    r = _ranges_spec(ranges or TUNED_RANGES)
    return {
        "passive": "passive",
        "fuzzy-pid": f"fuzzy-pid:{r}",
        "fuzzy-de-pid": f"fuzzy-de-pid:{r}",
        "skyhook": "skyhook",
        "groundhook": "groundhook",
        "hybrid": "hybrid:alpha=0.5",
        "mr-0V": "constant:voltage=0",
        "mr-vmax": "constant:voltage=2.25",
        # Beyond the paper: the same online DE minimising |body acceleration| instead of
        # |body displacement| over the horizon.
        "fuzzy-de-pid-acc": f"fuzzy-de-pid:{r},objective=acc",
    }


PAPER_CONTROLLERS = ("passive", "fuzzy-pid", "fuzzy-de-pid")

# The sensing block (beyond the paper): the same controllers with the ``car`` sensor set
# (two accelerometers and a travel sensor, Kalman estimates; semiactive.sensing) instead of the
# full true state.  Keys get SENSING_SUFFIX so the paper's tables (``ideal``) never mix them.
SENSING_SET = "car"
SENSING_SUFFIX = "@car"
SENSING_CONTROLLERS = ("passive", "fuzzy-pid", "fuzzy-de-pid", "skyhook", "groundhook")
SENSING_ROADS = ("random-9cm", "iso-C-20")

ROADS: dict[str, tuple[str, bool]] = {
    # key: (spec, random)
    "sine-4cm": ("sine:amplitude=0.04,frequency=2", False),
    "sine-8cm": ("sine:amplitude=0.08,frequency=2", False),
    "sine-12cm": ("sine:amplitude=0.12,frequency=2", False),
    "random-9cm": ("random:amplitude=0.09", True),
    "iso-C-20": ("iso8608:class=C,speed=20", True),
}
PAPER_ROADS = ("sine-4cm", "sine-8cm", "sine-12cm", "random-9cm")
VEHICLES = ("paper-sim", "paper-rig")

# The physical block (beyond the paper): Tables 7/8's rows (PAPER_ROADS x PAPER_CONTROLLERS)
# on the physical car.  ``paper-sim-physical`` is the preset of
# ``paper-sim:contact=unilateral,stops=progressive`` (stroke 0.1 m; the same parameters, see
# models.vehicle.VEHICLE_PRESETS): a preset name keeps run ids valid file names.
PHYSICAL_VEHICLE = "paper-sim-physical"
PHYSICAL_CONTROLLERS = PAPER_CONTROLLERS
PHYSICAL_ROADS = PAPER_ROADS

# Paper Table 7 (RMS body acceleration, m/s^2) and Table 8 (improvement, %), REFERENCE s. 3.
PAPER_TABLE7: dict[str, dict[str, float]] = {
    "sine-4cm": {"fuzzy-de-pid": 0.2539, "fuzzy-pid": 0.3223, "passive": 0.3244},
    "sine-8cm": {"fuzzy-de-pid": 0.0805, "fuzzy-pid": 0.08419, "passive": 0.5218},
    "sine-12cm": {"fuzzy-de-pid": 1.0591, "fuzzy-pid": 1.0669, "passive": 5.1274},
    "random-9cm": {"fuzzy-de-pid": 0.1082, "fuzzy-pid": 0.1131, "passive": 0.1191},
}
PAPER_TABLE8: dict[str, dict[str, float]] = {
    "sine-4cm": {"vs_fuzzy_pid": 21.0, "vs_passive": 22.0},
    "sine-8cm": {"vs_fuzzy_pid": 4.0, "vs_passive": 85.0},
    "sine-12cm": {"vs_fuzzy_pid": 1.0, "vs_passive": 79.0},
    "random-9cm": {"vs_fuzzy_pid": 4.0, "vs_passive": 9.0},
}


@dataclass(frozen=True)
class RunSpec:
    """One simulation of the study."""

    vehicle: str
    road_key: str
    road: str
    controller_key: str
    controller: str
    seed: int
    duration: float
    settle: float
    sensors: str = "ideal"

    @property
    def run_id(self) -> str:
        """File stem of the run's result under ``runs/``."""
        rid = f"{self.vehicle}__{self.road_key}__{self.controller_key}__s{self.seed}"
        return rid if self.sensors == "ideal" else f"{rid}__{self.sensors}"

    def config(self) -> SimulationConfig:
        """The simulation configuration (the same object the CLI builds)."""
        return SimulationConfig.build(
            vehicle=self.vehicle, damper="paper", controller=self.controller, road=self.road,
            duration=self.duration, settle=self.settle, seed=self.seed, sensors=self.sensors,
        )  # fmt: skip

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class StudySettings:
    """Sizes of the study: seeds and durations [s]."""

    seeds: int = 10
    sine_duration: float = 10.0
    sine_settle: float = 5.0
    random_duration: float = 20.0
    random_settle: float = 2.0

    @classmethod
    def quick(cls) -> StudySettings:
        """The ``--quick`` study (CI): 3 seeds, shorter runs."""
        return cls(seeds=3, sine_duration=6.0, sine_settle=3.0, random_duration=8.0,
                   random_settle=2.0)  # fmt: skip


def paper_study(settings: StudySettings | None = None) -> list[RunSpec]:
    """All runs of the study, paper's vehicle first."""
    st = settings or StudySettings()
    runs = []
    ctrls = controllers()
    for veh in VEHICLES:
        for road_key, (road, random) in ROADS.items():
            seeds = range(1, st.seeds + 1) if random else (1,)
            dur = st.random_duration if random else st.sine_duration
            settle = st.random_settle if random else st.sine_settle
            for ckey, cspec in ctrls.items():
                for seed in seeds:
                    runs.append(RunSpec(veh, road_key, road, ckey, cspec, seed, dur, settle))
    return runs + physical_block(st) + sensing_block(st)


def physical_block(settings: StudySettings | None = None) -> list[RunSpec]:
    """Runs of the physical block: the rows of Tables 7/8 (:data:`PHYSICAL_ROADS` x
    :data:`PHYSICAL_CONTROLLERS`, the study's seeds and durations) on
    :data:`PHYSICAL_VEHICLE`, the car with lift-off and bump/rebound stops."""
    st = settings or StudySettings()
    ctrls = controllers()
    runs = []
    for road_key in PHYSICAL_ROADS:
        road, random = ROADS[road_key]
        seeds = range(1, st.seeds + 1) if random else (1,)
        dur = st.random_duration if random else st.sine_duration
        settle = st.random_settle if random else st.sine_settle
        for ckey in PHYSICAL_CONTROLLERS:
            for seed in seeds:
                runs.append(RunSpec(PHYSICAL_VEHICLE, road_key, road, ckey, ctrls[ckey], seed, dur,
                                    settle))  # fmt: skip
    return runs


def sensing_block(settings: StudySettings | None = None) -> list[RunSpec]:
    """Runs of the sensing block: :data:`SENSING_CONTROLLERS` with the ``car`` sensors on the
    random roads of :data:`SENSING_ROADS`, paper-sim vehicle, the study's seeds."""
    st = settings or StudySettings()
    ctrls = controllers()
    runs = []
    for road_key in SENSING_ROADS:
        road, _ = ROADS[road_key]
        for ckey in SENSING_CONTROLLERS:
            for seed in range(1, st.seeds + 1):
                runs.append(RunSpec("paper-sim", road_key, road, ckey + SENSING_SUFFIX, ctrls[ckey],
                                    seed, st.random_duration, st.random_settle, SENSING_SET))  # fmt: skip
    return runs


# Series the study's figures read from saved runs (semiactive.studies.figures): a study keeps
# every run's metrics and tables, and the time series of these runs only (the rest of a run
# is dropped unless --keep-series).  tests/studies/test_report.py draws every figure from runs
# stored this way.
FIGURE_VEHICLE = "paper-sim"
#: Controllers of the body-acceleration PSD figure (every road, every seed).
FIGURE_PSD_CONTROLLERS = ("passive", "fuzzy-pid", "fuzzy-de-pid", "skyhook")
#: The random road of the paper's Figures 20 and 21 (seed 1).
FIGURE_RANDOM_ROAD = "random-9cm"


def distinct_runs(settings: StudySettings | None = None, *, duration: float | None = None
                  ) -> list[RunSpec]:  # fmt: skip
    """One run per distinct (vehicle, road, controller, sensor set) of the study, seed 1.

    Used to hold the faces of a run to one another (``tests/simulation/test_faces_agree.py``)
    and to fingerprint a revision (``benchmarks/fingerprint.py``).  ``duration`` [s], when
    given, shortens every run (settle 0).
    """
    seen, out = set(), []
    for s in paper_study(settings):
        key = (s.vehicle, s.road_key, s.controller_key, s.sensors)
        if key not in seen and s.seed == 1:
            seen.add(key)
            out.append(s if duration is None else replace(s, duration=duration, settle=0.0))
    return out


def figure_series(spec: RunSpec) -> tuple[str, ...]:
    """Columns of run ``spec`` that the study's figures read (empty: none, keep metrics only).

    ``t`` is listed whenever another column is.  Figures 18 and 19 (sines) and 20/21 (random
    road, seed 1) read the paper's controllers' travel, body acceleration and road; the
    PSD figure the body acceleration of :data:`FIGURE_PSD_CONTROLLERS` on every road and seed;
    the DE-gain figure the gains of Fuzzy-PID and Fuzzy-DE-PID on the 4 cm sine; the DE
    histogram the generations of every Fuzzy-DE-PID run.
    """
    if spec.vehicle != FIGURE_VEHICLE or spec.sensors != "ideal":
        return ()
    cols: list[str] = []
    ctrl, road = spec.controller_key, spec.road_key
    # The figures show seed 1 (a sine has that one seed only).
    first = spec.seed == 1 or not ROADS.get(road, ("", True))[1]
    if ctrl in FIGURE_PSD_CONTROLLERS:
        cols.append("body_acc")
    if ctrl in PAPER_CONTROLLERS and first and road.startswith("sine-"):
        cols += ["susp_travel"]
    if ctrl in PAPER_CONTROLLERS and first and road == FIGURE_RANDOM_ROAD:
        cols += ["road", "body_acc", "susp_travel"]
    if ctrl in ("fuzzy-pid", "fuzzy-de-pid") and first and road == "sine-4cm":
        cols += ["kp", "ki", "kd"]
    if ctrl == "fuzzy-de-pid":
        cols.append("de_generations")
    return ("t", *dict.fromkeys(cols)) if cols else ()
