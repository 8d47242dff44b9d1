"""Identification: compiled batch loss against its plain twin, the step rule, the model
reductions, recovery of known parameters from synthetic data, determinism, TOML output."""

import tomllib

import numpy as np
import pytest
from damper_records import TRUE_DAMPER, synthetic_motion, synthetic_record
from scipy.integrate import solve_ivp

from semiactive.base.errors import ConfigError
from semiactive.identification.data import make_record
from semiactive.identification.fit import (
    FitProblem,
    FitSettings,
    batch_loss,
    batch_loss_plain,
    identify,
    n_substeps,
)
from semiactive.identification.models import MODELS, get_model
from semiactive.identification.validate import validate
from semiactive.models.damper import PARAM_NAMES, SpencerDamper
from semiactive.models.kernels import simulate_damper_kernel
from semiactive.simulation.damper_bench import simulate_damper
from semiactive.simulation.integrators import max_default_step


def nrmse(a, ref):
    return float(np.sqrt(np.mean((a - ref) ** 2)) / np.std(ref))


def _random_sets(spec, k, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.array(spec.bounds()).T
    return spec.unpack(lo + (hi - lo) * rng.random((k, spec.dim)), 2.25)


@pytest.mark.parametrize("model", list(MODELS))
@pytest.mark.parametrize("loss", ["soft_l1", "mse"])
def test_batch_kernel_matches_plain_twin(synth, model, loss):
    # The twin aligns the record with numpy's interp and runs the public simulate_damper.
    rec, _ = synth
    spec = get_model(model).with_delay()
    P, delay = _random_sets(spec, 5, seed=11)
    truth = TRUE_DAMPER.replace(m_e=2.0, v_c=0.3, q=0.4) if spec.extended else TRUE_DAMPER
    P = np.vstack([P, np.pad(truth.packed(), (0, P.shape[1] - truth.packed().size))])
    delay = np.append(delay, 0.0013)  # 1.3 samples of the 1 kHz record
    prob = FitProblem(rec, loss=loss)
    a = batch_loss(prob, P, delay)
    b = batch_loss_plain(prob, P, delay)
    np.testing.assert_allclose(a, b, rtol=1e-10)
    assert a[-1] < 1e29 and np.count_nonzero(a < 1e29) >= 3  # rows simulated, not refused


def test_sensor_delay_is_recovered_from_a_shifted_record():
    # A record whose motion channel lags the force by 1.4 samples: the fit finds the lag.
    t, x, xd, v = synthetic_motion(1.0, 1000.0, seed=3)
    f = simulate_damper(TRUE_DAMPER, t, x, xd, v)
    lag = 1.4e-3
    rec = make_record(t, np.interp(t - lag, t, x), v, f, np.interp(t - lag, t, xd))
    spec = get_model("spencer").with_delay()
    prob = FitProblem(rec, loss="mse")
    theta = np.tile(spec.to_search(TRUE_DAMPER), (31, 1))
    theta[:, -1] = np.linspace(0, 1.5e-3, 31)
    loss = batch_loss(prob, *spec.unpack(theta, 2.25))
    assert theta[np.argmin(loss), -1] == pytest.approx(lag, abs=0.06e-3)


def test_substeps_follow_the_simulation_step_rule():
    P, _ = _random_sets(get_model("spencer"), 30, seed=2)
    ts = 1 / 3004.8
    ns = n_substeps(P, ts)
    for row, n in zip(P, ns, strict=True):
        d = SpencerDamper(**dict(zip(PARAM_NAMES, row.tolist(), strict=True)))
        assert n == max(1, int(np.ceil(ts / max_default_step(None, d) - 1e-9)))


@pytest.mark.parametrize("n", [2.0, 1.4])
def test_scale_invariance_justifies_fixing_A(n):
    # z -> s z with alpha/s, A*s, gamma and beta * s^(1-n) leaves the force unchanged.
    t, x, xd, v = synthetic_motion(1.0, 1000.0, seed=4)
    d1 = TRUE_DAMPER.replace(n=n, gamma=TRUE_DAMPER.gamma * 0.01 ** (2 - n),
                             beta=TRUE_DAMPER.beta * 0.01 ** (2 - n))  # fmt: skip
    s = 2.7
    d2 = d1.replace(
        alpha_a=d1.alpha_a / s, alpha_b=d1.alpha_b / s, A=d1.A * s,
        gamma=d1.gamma * s ** (1 - n), beta=d1.beta * s ** (1 - n),
    )  # fmt: skip
    f1 = simulate_damper(d1, t, x, xd, v)
    f2 = simulate_damper(d2, t, x, xd, v)
    assert np.std(f1) > 100.0
    assert nrmse(f2, f1) < 1e-6


def test_extended_model_noop_equals_core_and_matches_radau():
    t, x, xd, v = synthetic_motion(0.5, 2000.0, seed=5, f_hi=20.0)
    f_core = simulate_damper(TRUE_DAMPER, t, x, xd, v)
    f_noop = simulate_damper(TRUE_DAMPER.replace(m_e=0.0, q=0.0, v_c=0.2), t, x, xd, v)
    np.testing.assert_array_equal(f_noop, f_core)
    # Independent reference: the extended ODE written out here, integrated by Radau.
    m_e, v_c, q = 3.0, 0.05, 0.6
    d = TRUE_DAMPER
    xs = lambda tt: np.interp(tt, t, x)  # noqa: E731
    vs = lambda tt: np.interp(tt, t, xd)  # noqa: E731
    vcmd = lambda tt: v[min(int(np.floor(tt * 2000.0 + 1e-9)), v.size - 1)]  # noqa: E731

    def rates(tt, s):
        y, z, u = s
        c0 = (d.c0a + d.c0b * u) * (1 + abs(vs(tt)) / v_c) ** (-q)
        c1 = d.c1a + d.c1b * u
        yd = ((d.alpha_a + d.alpha_b * u) * z + c0 * vs(tt) + d.k0 * (xs(tt) - y)) / (c0 + c1)
        w = vs(tt) - yd
        zd = -d.gamma * abs(w) * z * abs(z) - d.beta * w * z * z + d.A * w
        return [yd, zd, -d.eta * (u - vcmd(tt))], c1 * yd

    sol = solve_ivp(lambda tt, s: rates(tt, s)[0], (0, t[-1]), [x[0], 0, 0], method="Radau",
                    rtol=1e-9, atol=1e-12, t_eval=t, max_step=1 / 2000.0)  # fmt: skip
    acc = np.gradient(xd, t[1] - t[0])
    f_ref = np.array([rates(tt, sol.y[:, i])[1] for i, tt in enumerate(t)])
    f_ref += d.k1 * (x - d.x0) + m_e * acc
    ext = d.replace(m_e=m_e, v_c=v_c, q=q)
    f_ext = simulate_damper(ext, t, x, xd, v)
    assert nrmse(f_ext, f_ref) < 0.01  # default step, 20 Hz content
    # Second order: a 16 times finer step converges onto the reference.
    st, f_fine = np.array([x[0], 0.0, 0.0]), np.empty(t.size)
    simulate_damper_kernel(x, xd, acc, v, 64, (t[1] - t[0]) / 64, ext.packed(), st, f_fine)
    assert nrmse(f_fine, f_ref) < 1e-4


def test_identify_recovers_known_parameters():
    # 2 s of synthetic data from TRUE_DAMPER with 1 % force noise; the search starts from
    # Spencer 1997 (in the initial population), far from the truth.
    rec, f_true = synthetic_record(duration=2.0, fs=1000.0, seed=0, noise=0.01)
    s = FitSettings(model="spencer", fit_delay=False, seed=1, maxiter=100, popsize=6, loss="mse",
                    max_evaluations=20_000, polish_iter=60)  # fmt: skip
    res = identify(rec, s)
    f_fit = simulate_damper(res.damper, rec.t, rec.displacement, rec.velocity, rec.voltage)
    assert nrmse(f_fit, f_true) < 0.01  # the force within 1 %
    assert res.nrmse < 0.0125  # against the noisy record: about the 1 % noise
    # The parameters that shape the loops within a few percent (k0, c1b and k1 move the
    # force by less than the noise here and are not identifiable from this record).
    for k in ("c0a", "c1a", "alpha_a", "alpha_b", "gamma", "eta"):
        assert getattr(res.damper, k) == pytest.approx(getattr(TRUE_DAMPER, k), rel=0.05), k
    assert res.damper.preload == pytest.approx(TRUE_DAMPER.preload, abs=5.0)


def test_identify_is_deterministic_for_a_seed(synth):
    rec, _ = synth
    s = FitSettings(model="spencer", fit_delay=False, seed=7, maxiter=4, popsize=3, polish_iter=3)
    a, b = identify(rec, s), identify(rec, s)
    assert a.parameters() == b.parameters()
    assert a.stopped_by == "maxiter" and a.generations == 4
    c = identify(rec, FitSettings(model="spencer", fit_delay=False, seed=8, maxiter=4, popsize=3,
                                  polish_iter=3))  # fmt: skip
    assert c.parameters() != a.parameters()


def test_evaluation_budget_stops_the_search_reproducibly(synth):
    rec, _ = synth
    s = FitSettings(model="spencer", seed=0, maxiter=10_000, popsize=3, max_evaluations=300,
                    polish_iter=5)  # fmt: skip
    a, b = identify(rec, s), identify(rec, s)
    assert a.stopped_by == "evaluations" and a.generations < 10_000
    assert a.evaluations <= 300 + 3 * 13 + 14  # at most one generation and one batch over
    assert a.parameters() == b.parameters()
    w = identify(rec, FitSettings(model="spencer", seed=0, maxiter=10_000, popsize=3,
                                  budget=0.5, polish_iter=0, max_evaluations=10**7))  # fmt: skip
    assert w.stopped_by == "wall-clock"


@pytest.mark.parametrize("model", list(MODELS))
def test_toml_round_trip(tmp_path, synth, model):
    rec, _ = synth
    res = identify(rec, FitSettings(model=model, seed=0, maxiter=3, popsize=3, polish_iter=0))
    path = res.write_toml(tmp_path / "fit.toml")
    d = SpencerDamper.from_toml(path)  # every identified model is a core damper
    for k in (*PARAM_NAMES, "sensor_delay"):
        assert getattr(d, k) == getattr(res.damper, k), k
    data = tomllib.loads(path.read_text())
    assert data["model"] == model
    meta = data["metadata"]
    assert meta["data_sha256"] == rec.sha256 and meta["data_file"] == rec.source
    assert meta["settings"]["seed"] == 0 and meta["n_excluded"] == rec.n_excluded
    assert meta["nrmse_fit_record"] == pytest.approx(res.nrmse)
    assert "numpy" in meta["versions"] and meta["wall_time_s"] > 0
    # The reported NRMSE is that of an independent simulation of the written file.
    assert validate(str(path), rec).metrics["nrmse"] == pytest.approx(res.nrmse, rel=1e-12)


def test_older_extension_tables_are_read(tmp_path):
    text = "\n".join(f"{k} = {getattr(TRUE_DAMPER, k)!r}" for k in PARAM_NAMES[:15])
    text = 'model = "spencer-inertia"\n' + text + "\n[extension]\nmodel = 'spencer-inertia'\n"
    path = tmp_path / "old.toml"
    path.write_text(text + "m_e = 2.5\nv_c = 1.0\nq = 0.0\n")
    d = SpencerDamper.from_toml(path)
    assert d.m_e == 2.5 and d.model == "spencer-inertia"


def test_written_toml_is_accepted_by_the_cli(tmp_path, synth):
    from typer.testing import CliRunner

    from semiactive.cli.main import app

    rec, _ = synth
    for model in ("spencer", "spencer-ext"):
        s = FitSettings(model=model, seed=0, maxiter=2, popsize=3, polish_iter=0)
        path = identify(rec.segment(0.0, 0.3), s).write_toml(tmp_path / f"{model}.toml")
        out = CliRunner().invoke(
            app, ["damper", "--damper", str(path), "--duration", "0.2", "--json"]
        )
        assert out.exit_code == 0, out.output
        out = CliRunner().invoke(
            app, ["simulate", "--damper", str(path), "--duration", "1.0", "--json"]
        )
        assert out.exit_code == 0, out.output


def test_settings_errors():
    with pytest.raises(ConfigError, match="model"):
        FitSettings(model="bogus")
    for kw in ({"budget": 0}, {"maxiter": 0}, {"popsize": 1}, {"loss": "l2"}, {"jobs": 0},
               {"loss_scale": -1.0}, {"seed": -1}, {"max_evaluations": 0}):  # fmt: skip
        with pytest.raises(ConfigError):
            FitSettings(**kw)
