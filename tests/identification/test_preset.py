"""The shipped ``dyke-fit`` (spencer-vh) and ``dyke-fit-ext`` (spencer-ext) dampers: their
provenance checks out against the measured records."""

import pytest
from damper_records import FIT_FILE, HELD_OUT_FILE, needs_shared_data

from semiactive import simulate
from semiactive.identification.data import file_sha256, load_record
from semiactive.identification.validate import validate
from semiactive.models.damper import DAMPER_PROVENANCE, SpencerDamper


@pytest.mark.parametrize("name", ["dyke-fit", "dyke-fit-ext"])
def test_dyke_fit_scores_as_its_provenance_says(name):
    needs_shared_data()
    prov = DAMPER_PROVENANCE[name]
    assert SpencerDamper.preset(name).model == prov["model"]
    assert file_sha256(FIT_FILE) == prov["data_sha256"]
    assert file_sha256(HELD_OUT_FILE) == prov["held_out_sha256"]
    held = validate(name, load_record(HELD_OUT_FILE)).metrics
    assert held["nrmse"] == pytest.approx(prov["held_out_nrmse"], abs=1e-3)
    assert held["nrmse_free_offset"] == pytest.approx(prov["held_out_nrmse_free_offset"], abs=1e-3)
    fit = load_record(FIT_FILE)
    for key, (a, b) in (("nrmse_ransim_u_0_10s", (0.0, 10.0)),
                        ("nrmse_ransim_u_10_19.5s", (10.0, 19.5))):  # fmt: skip
        got = validate(name, fit.segment(a, b)).metrics["nrmse"]
        assert got == pytest.approx(prov[key], abs=1e-3), key
    assert validate(name, fit).metrics["nrmse"] == pytest.approx(prov["nrmse_fit_record"], abs=1e-3)


def test_dyke_fit_runs_in_the_closed_loop():
    d = SpencerDamper.preset("dyke-fit")
    assert d.model == "spencer-vh" and d.m_e > 0 and d.A_b != 0
    r = simulate(damper="dyke-fit", controller="skyhook", road="sine:amplitude=0.02,frequency=2",
                 duration=1.0)  # fmt: skip
    assert r["damper_force"].std() > 0 and r.config["damper"]["m_e"] == d.m_e


def test_dyke_fit_is_the_best_held_out_and_the_default_model():
    from semiactive.identification.models import DEFAULT_MODEL

    vh, ext = DAMPER_PROVENANCE["dyke-fit"], DAMPER_PROVENANCE["dyke-fit-ext"]
    assert vh["held_out_nrmse"] < ext["held_out_nrmse"]
    assert DEFAULT_MODEL == vh["model"] == "spencer-vh"
