"""Virtual-rig physics against closed forms and against the simulation kernels."""

import math

import numpy as np
import pytest

from semiactive.models.kernels import N_STATE
from semiactive.models.vehicle import G_STANDARD
from semiactive.rig import plant as P
from semiactive.rig.config import RigConfig
from semiactive.simulation import kernels as K
from semiactive.simulation.integrators import choose_step
from semiactive.simulation.plant import Plant

CFG = RigConfig.load("paper-rig")
PL = Plant(CFG.vehicle, CFG.damper, 0.0)
H, NSUB = choose_step(CFG.period, CFG.vehicle, CFG.damper, None)


def _work():
    return [np.zeros(N_STATE) for _ in range(3)]


def test_pressure_fill_and_lift_off_time_closed_form():
    shp = P.pack_shaker(CFG)
    sh = np.zeros(P.ShakerState.size)
    s = np.zeros(N_STATE)
    sc = CFG.shaker
    load = (CFG.vehicle.ms + CFG.vehicle.mu + sc.plate_mass) * G_STANDARD + sc.friction * 0
    t_lift = -sc.tau_fill * math.log(1 - load / (sc.supply_pressure * sc.piston_area))
    k_lift = None
    for k in range(200):
        P.rig_advance(s, sh, shp, 1, 0.0, NSUB, H, PL.vp, PL.dp, *_work())
        if k == 9:
            t = 10 * CFG.period
            assert sh[P.ShakerState.p] == pytest.approx(
                sc.supply_pressure * (1 - math.exp(-t / sc.tau_fill)), rel=1e-9
            )
        if k_lift is None and sh[P.ShakerState.x] > 0:
            k_lift = k
    # the plate leaves its lower stop when p A exceeds the static load (friction is ~0 at rest)
    assert abs((k_lift + 1) * CFG.period - t_lift) <= 2 * CFG.period
    assert 0 < sh[P.ShakerState.x] <= sc.stroke


def test_plate_stays_within_end_stops():
    shp = P.pack_shaker(CFG)
    sh = np.zeros(P.ShakerState.size)
    s = np.zeros(N_STATE)
    xs = []
    for k in range(3000):
        P.rig_advance(s, sh, shp, int((k // 250) % 2 == 0), 1.0, NSUB, H, PL.vp, PL.dp, *_work())
        xs.append(sh[P.ShakerState.x])
    assert min(xs) == 0.0 and max(xs) == CFG.shaker.stroke


def test_quarter_car_matches_simulation_kernel_on_the_same_road():
    # With the driver lag off, rig_advance is the simulation's advance() with the plate as
    # road: replay the plate trajectory through K.advance and compare the car states.
    import dataclasses

    cfg = dataclasses.replace(CFG, driver=dataclasses.replace(CFG.driver, lag=0.0))
    shp = P.pack_shaker(cfg)
    s = np.zeros(N_STATE)
    sh = np.zeros(P.ShakerState.size)
    road = [0.0]
    states = []
    u = 1.3
    for k in range(1500):
        valve = int((k // 250) % 2 == 0)
        P.rig_advance(s, sh, shp, valve, u, NSUB, H, PL.vp, PL.dp, *_work())
        states.append(s.copy())
        road.append(sh[P.ShakerState.x])
    # K.advance with road sampled once per period (linear in between) differs from the rig's
    # sub-step road only inside periods; over 1.5 s the states agree closely.
    s2 = np.zeros(N_STATE)
    road_grid = np.interp(np.arange(1500 * NSUB + 1) * H, np.arange(1501) * CFG.period, road)
    for k in range(1500):
        K.advance(s2, road_grid, k * NSUB, NSUB, H, u, PL.vp, PL.dp, *_work())
    assert np.allclose(states[-1][:4], s2[:4], atol=2e-3 * np.abs(np.array(states)[:, :4]).max())
