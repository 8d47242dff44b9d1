"""The clairvoyant bound: gradient, replay, bound property, active LQ against references."""

import dataclasses

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control.replay import Replay, load_voltage, save_voltage
from semiactive.metrics._sos import sosfilt
from semiactive.metrics.iso2631 import weighting_sos
from semiactive.models.vehicle import QuarterCar
from semiactive.simulation import SimulationConfig, run, simulate
from semiactive.simulation import bound as B

RUN = dict(vehicle="paper-sim", damper="paper", road="iso8608:class=C,speed=20", duration=3.0,
           settle=1.0, seed=1)  # fmt: skip
ITER = 30


@pytest.fixture(scope="module")
def cfg():
    return SimulationConfig.build(**RUN)


@pytest.fixture(scope="module")
def prob(cfg):
    return B._problem(cfg)


@pytest.fixture(scope="module")
def front(cfg):
    """Comfort-only point and two travel weights, each from 0 V only (no warm start from the
    controllers it is compared with)."""
    return B.bound_front(cfg, travel_weights=(0.0, 1e4, 1e5), iterations=ITER, starts=("zero",))


@pytest.fixture(scope="module")
def comfort(cfg):
    return B.bound(cfg, iterations=ITER, starts=("zero",))


def _metrics(cfg, **kw):
    m = simulate(cfg.model_copy(update=kw)).metrics
    return m["rms_susp_travel"], m["rms_body_acc_wk"]


# -- gradient -------------------------------------------------------------------------------
@pytest.mark.parametrize("hold", [1, 3])
def test_adjoint_gradient_matches_finite_differences_of_the_cost(prob, hold):
    rng = np.random.default_rng(7)
    n = -(-prob.n_ctrl // hold)
    v = rng.uniform(0.0, prob.v_max, n)
    j, g, _ = B.cost_and_gradient(prob, v, hold)
    assert j == pytest.approx(B.cost_of(prob, v, hold), rel=1e-14)
    for k in range(2):
        d = np.random.default_rng(100 + k).normal(size=n)
        # A step of 1e-5 V: the cost is piecewise smooth (a sub-step count that changes is a
        # jump of the plant step), and larger steps along d cross a jump here.
        e = 1e-5
        fd = (B.cost_of(prob, v + e * d, hold) - B.cost_of(prob, v - e * d, hold)) / (2 * e)
        assert g @ d == pytest.approx(fd, rel=1e-5)
    for i in (n // 3, n - 5):  # single commands (the last ones reach few samples)
        vp, vm = v.copy(), v.copy()
        vp[i] += 1e-4
        vm[i] -= 1e-4
        fd = (B.cost_of(prob, vp, hold) - B.cost_of(prob, vm, hold)) / 2e-4
        assert g[i] == pytest.approx(fd, rel=1e-3, abs=1e-9)
    assert g[-1] == 0.0 or hold > 1  # the last period's command reaches no sample


def test_weighted_gradient_matches_finite_differences(cfg):
    p = B._problem(cfg, w_travel=1e4, w_tyre=1e-6)
    v = np.random.default_rng(3).uniform(0.0, p.v_max, p.n_ctrl)
    _, g, tm = B.cost_and_gradient(p, v)
    assert tm["cost"] == pytest.approx(tm["ms_aw"] + 1e4 * tm["ms_travel"] + 1e-6 * tm["ms_tyre"])
    d = np.random.default_rng(5).normal(size=v.size)
    fd = (B.cost_of(p, v + 1e-5 * d) - B.cost_of(p, v - 1e-5 * d)) / 2e-5
    assert g @ d == pytest.approx(fd, rel=1e-5)


# -- the cost is the metric, the bound is a run ---------------------------------------------
def test_cost_is_the_simulation_metric_and_replay_reproduces_it(cfg, prob):
    v = np.random.default_rng(11).uniform(0.0, prob.v_max, prob.n_ctrl)
    S, acc = B._forward(prob, v)
    tm = B._terms(prob, S, acc)
    res = run(cfg.model_copy(update={"controller": Replay(v)}))
    assert np.array_equal(res["body_acc"], acc)  # the same compiled plant step, bit for bit
    assert np.array_equal(res["susp_travel"], tm["travel"])
    assert np.array_equal(res["voltage"], v)
    m = res.metrics
    assert m["rms_body_acc_wk"] == pytest.approx(np.sqrt(tm["ms_aw"]), rel=1e-9)
    assert m["rms_susp_travel"] == pytest.approx(np.sqrt(tm["ms_travel"]), rel=1e-9)
    assert m["rms_tyre_load"] == pytest.approx(np.sqrt(tm["ms_tyre"]), rel=1e-9)


def test_bound_result_metrics_come_from_the_replay(comfort):
    b = comfort
    assert b.metrics["rms_body_acc_wk"] == pytest.approx(np.sqrt(b.cost), rel=1e-9)
    assert b.voltage.shape == (3000,) and b.voltage.min() >= 0 and b.voltage.max() <= 2.25
    for k in ("rms_body_acc", "vdv_wk", "mtvv_wk", "rms_susp_travel", "rms_tyre_load", "comfort"):
        assert k in b.metrics
    d = b.to_dict()
    assert d["config"]["versions"]["source_hash"]
    assert d["config"]["controller"]["type"] == "bound"
    df = b.to_pandas()
    assert {"t", "voltage", "body_acc", "active_force", "active_body_acc"} <= set(df.columns)


def test_bound_beats_constant_voltages_skyhook_and_classical_laws(cfg, comfort):
    acc = comfort.metrics["rms_body_acc_wk"]
    for c in ("constant:voltage=0", "constant:voltage=0.5", "constant:voltage=1",
              "constant:voltage=2.25", "skyhook", "groundhook", "hybrid:alpha=0.5",
              "fuzzy-pid"):  # fmt: skip
        assert acc <= _metrics(cfg, controller=c)[1], c
    # clearly below 0 V, the best constant command of this run
    assert acc < 0.97 * _metrics(cfg, controller="constant:voltage=0")[1]


def test_no_passive_damping_is_beyond_the_front(cfg, front):
    """Passive cs from 2000 to 5000: none has lower weighted acceleration at its travel."""
    car = QuarterCar.resolve("paper-sim")
    lo = min(p["semiactive"]["rms_susp_travel"] for p in front.points)
    checked = 0
    for cs in (2000.0, 2500.0, 3500.0, 5000.0):
        tr, acc = _metrics(cfg, vehicle=dataclasses.replace(car, cs=cs), controller="passive")
        assert tr >= lo, cs  # the front covers these travels
        # past the comfort-only point the front is flat: no semi-active run has less a_w
        ref = B.bound_at_travel(front, tr)
        assert ref <= acc, (cs, tr, acc, ref)
        checked += 1
    assert checked == 4


def test_active_lq_is_below_the_semiactive_bound_at_the_same_weights(front, comfort):
    assert comfort.active_lq["metrics"]["rms_body_acc_wk"] <= comfort.metrics["rms_body_acc_wk"]
    for p in front.points:
        assert p["active"]["rms_body_acc_wk"] <= p["semiactive"]["rms_body_acc_wk"]
    for w in (1e4, 1e5):
        pt = next(p for p in front.points if p["w_travel"] == w)
        a = B.active_lq_bound(SimulationConfig.build(**RUN), w_travel=w)
        assert a["cost"] <= pt["cost"]


def test_convergence_figure(comfort):
    c = comfort.convergence
    assert c["iterations"] >= ITER // 2
    assert c["cost_at_limit"] <= c["cost_at_half"]
    assert 0.0 <= c["relative_change"] < 0.01  # doubling the iterations: under 1 %


def test_front_reads_at_any_travel_inside_it(front):
    pts = sorted((p["semiactive"]["rms_susp_travel"], p["semiactive"]["rms_body_acc_wk"])
                 for p in front.points)  # fmt: skip
    # more travel weight, less travel, more weighted acceleration
    assert pts[0][1] > pts[-1][1]
    mid = 0.5 * (pts[0][0] + pts[1][0])
    assert min(pts[0][1], pts[1][1]) <= B.bound_at_travel(front, mid) <= max(pts[0][1], pts[1][1])
    assert B.bound_at_travel(front, pts[0][0]) == pytest.approx(pts[0][1])
    with pytest.raises(ConfigError, match="^travel: "):
        B.bound_at_travel(front, 1e-4)
    assert B.bound_at_travel(front, 10.0) == pytest.approx(min(p[1] for p in pts))
    df = front.to_pandas()
    assert set(df["kind"]) == {"semiactive", "active"} and len(df) == 6


# -- active LQ against independent references -----------------------------------------------
def test_wk_state_space_is_the_sos_filter():
    sos = weighting_sos(1000.0)
    A, Bw, C, D = B.wk_state_space(sos)
    x = np.random.default_rng(0).normal(size=500)
    xi = np.zeros(A.shape[0])
    y = np.empty_like(x)
    for k, v in enumerate(x):
        y[k] = C @ xi + D * v
        xi = A @ xi + Bw * v
    assert np.max(np.abs(y - sosfilt(sos, x))) < 1e-12


def _lq_system(w_travel=1e4, w_tyre=1e-6):
    car = QuarterCar.resolve("paper-sim")
    return B.lq_matrices(car, 300.0, 1e-3, weighting_sos(1000.0), w_travel, w_tyre)


def test_lq_matches_brute_force_least_squares_on_a_short_horizon():
    s = _lq_system()
    s["rho"] = 1e-14
    Phi, Gam, Om, H, G = s["Phi"], s["Gam"], s["Om"], s["H"], s["G"]
    n, N = Phi.shape[0], 40
    rng = np.random.default_rng(2)
    w = rng.normal(scale=0.05, size=N)
    x0 = np.zeros(n)
    x0[[0, 1, 4]] = 0.01
    weight = np.r_[np.zeros(8), np.full(N - 8, 1.0 / (N - 8))]
    # X_k = T_k x0 + sum_j M_kj F_j + W_k: build the stacked outputs and solve the LS.
    rows, rhs = [], []
    Xf = np.zeros((N + 1, n, N))  # d X_k / d F_j
    X0 = np.zeros((N + 1, n))
    X0[0] = x0
    for k in range(N):
        X0[k + 1] = Phi @ X0[k] + Om * w[k]
        Xf[k + 1] = Phi @ Xf[k]
        Xf[k + 1][:, k] += Gam
    for k in range(N):
        sm = np.sqrt(weight[k])
        Mz = H @ Xf[k]
        Mz[:, k] += G
        rows.append(sm * Mz)
        rhs.append(-sm * (H @ X0[k]))
        e = np.zeros(N)
        e[k] = np.sqrt(s["rho"])
        rows.append(e[None, :])
        rhs.append(np.zeros(1))
    Amat, bvec = np.vstack(rows), np.concatenate(rhs)
    F_ls = np.linalg.lstsq(Amat, bvec, rcond=None)[0]
    cost_ls = float(np.sum((Amat @ F_ls - bvec) ** 2))
    sol = B.lq_solve(s, x0, w, weight)
    assert sol["cost"] == pytest.approx(cost_ls, rel=1e-9)
    assert np.allclose(sol["F"], F_ls, rtol=1e-6, atol=1e-6 * np.max(np.abs(F_ls)))


def test_lq_gain_converges_to_dlqr_on_a_long_horizon():
    control = pytest.importorskip("control")
    s = _lq_system()
    keep = [i for i in range(s["Phi"].shape[0]) if i != 4]  # drop the road state (zr = 0)
    A = s["Phi"][np.ix_(keep, keep)]
    Bm = s["Gam"][keep][:, None]
    Q, Sx, R = s["Q"][np.ix_(keep, keep)], s["S"][keep][:, None], s["R"]
    K_inf, _, _ = control.dlqr(A, Bm, Q, np.array([[R]]), Sx)
    sub = {**s, "Phi": A, "Gam": Bm[:, 0], "Om": np.zeros(len(keep)), "H": s["H"][:, keep]}
    N = 6000
    sol = B.lq_solve(sub, np.zeros(len(keep)), np.zeros(N), np.ones(N))
    K0 = sol["K"][0]
    assert np.linalg.norm(K0 - np.asarray(K_inf).ravel()) <= 1e-6 * np.linalg.norm(K_inf)


# -- replay and bad input -------------------------------------------------------------------
def test_replay_files_round_trip_and_run(tmp_path, cfg):
    v = np.random.default_rng(1).uniform(0, 2.25, 3000)
    a = run(cfg.model_copy(update={"controller": Replay(v)}))
    for name in ("v.csv", "v.npy"):
        save_voltage(tmp_path / name, v, 1e-3)
        assert np.array_equal(load_voltage(tmp_path / name), v)
        r = run(cfg.model_copy(update={"controller": f"replay:file={tmp_path / name}"}))
        assert np.array_equal(r["body_acc"], a["body_acc"])
    (tmp_path / "plain.csv").write_text("0.5\n1.0\n")
    r = simulate(cfg.model_copy(update={"controller": f"replay:file={tmp_path / 'plain.csv'},"
                                                      "after=2"}))  # fmt: skip
    assert list(r["voltage"][:3]) == [0.5, 1.0, 2.0]


def test_replay_bad_input_is_one_line(tmp_path, cfg):
    with pytest.raises(ConfigError, match=r"^controller\.voltage\[2\]: value 3\.0"):
        run(cfg.model_copy(update={"controller": Replay([0.0, 1.0, 3.0])}))
    with pytest.raises(ConfigError, match=r"^controller\.file: .*\.npy or \.csv"):
        run(cfg.model_copy(update={"controller": f"replay:file={tmp_path / 'x.txt'}"}))
    (tmp_path / "bad.csv").write_text("t,volts\n0,1\n")
    with pytest.raises(ConfigError, match="voltage' column"):
        load_voltage(tmp_path / "bad.csv")
    with pytest.raises(FileNotFoundError):
        load_voltage(tmp_path / "missing.npy")
    with pytest.raises(ConfigError, match="one of voltage"):
        Replay()


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"w_travel": -1.0}, "^w_travel: "), ({"w_tyre": float("nan")}, "^w_tyre: "),
     ({"iterations": 1}, "^iterations: "), ({"starts": ("nope",)}, "^starts: "),
     ({"hold": 0}, "^hold: "), ({"duration": -1.0}, "^duration: ")],
)  # fmt: skip
def test_bound_bad_input_is_one_line(kw, match):
    args = {**RUN, "duration": 2.0, **kw}
    with pytest.raises(ConfigError, match=match):
        B.semiactive_bound(**args)


def test_replay_python_path_equals_compiled_loop(cfg):
    from semiactive.control import PythonController

    v = np.random.default_rng(4).uniform(0, 2.25, 2500)  # shorter: 0 V after its end

    class Adapter(PythonController):
        name = "replay-python"

        def __init__(self, inner):
            self.inner = inner

        def setup(self, ctx):
            self.inner.setup(ctx)

        def reset(self, seed=None):
            self.inner.reset(seed)

        def step(self, m):
            return self.inner.step(m)

    a = run(cfg.model_copy(update={"controller": Replay(v)}))
    b = run(cfg.model_copy(update={"controller": Adapter(Replay(v))}))
    assert np.array_equal(a["voltage"], b["voltage"])
    assert np.array_equal(a["voltage"][:2500], v) and np.all(a["voltage"][2500:] == 0.0)
    assert np.array_equal(a["body_acc"], b["body_acc"])


MAP_LAWS = ("add", "add:mode=force", "sh-add", "sh-add:sensors=1", "skyhook:mode=continuous",
            "clipped-lq", "mpc:horizon=0.02", "mpc:q_travel=1000,horizon=0.02")  # fmt: skip


@pytest.mark.parametrize("sensors", ["ideal", "car"])
def test_no_controller_of_the_map_is_beyond_the_front(cfg, front, sensors):
    """The control map's laws on the run the front was computed for: none has a lower
    weighted acceleration than the front at its own travel (none of them is a start)."""
    lo = min(p["semiactive"]["rms_susp_travel"] for p in front.points)
    hi = max(p["semiactive"]["rms_susp_travel"] for p in front.points)
    for c in MAP_LAWS:
        tr, acc = _metrics(cfg, controller=c, sensors=sensors)
        assert tr >= lo, (c, tr, lo)  # the front covers the law's travel
        assert B.bound_at_travel(front, min(tr, hi)) <= acc, (c, tr, acc)


def test_bound_result_plot(comfort):
    import matplotlib

    matplotlib.use("Agg")
    fig = comfort.plot()
    assert len(fig.axes) == 2
