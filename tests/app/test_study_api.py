"""The study view's sweep through the HTTP API on a live server bound to 127.0.0.1.

The panel starts ``semiactive sweep`` (the CLI's run path: ``semiactive.studies.sweep``, a
Dask LocalCluster on loopback) in a child; the rows it links are checked against
``semiactive simulate --json`` of the same configuration, exactly.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import time

import httpx
import pytest
from panel_helpers import REPO

STUDY = """\
[base]
vehicle = "paper-sim"
damper = "paper"
road = "iso8608:class=C,speed=20"
duration = 1.5
settle = 0.25
seed = 3

[grid]
controller = ["passive", "skyhook"]
"""


def _session(sid):
    """Processes of session ``sid`` (Linux /proc; [] elsewhere)."""
    import os
    from pathlib import Path

    out = []
    for p in Path("/proc").glob("[0-9]*"):
        try:
            if os.getsid(int(p.name)) == sid:
                out.append(int(p.name))
        except (OSError, ValueError):
            continue
    return out


def _wait(c, url, jid, timeout=240.0):
    end = time.monotonic() + timeout
    seen = []
    while time.monotonic() < end:
        body = c.get(f"{url}/api/studies/{jid}").json()
        seen.append((body["done"], body["total"]))
        if body["state"] != "running":
            return body, seen
        time.sleep(0.25)
    raise AssertionError(f"study {jid} did not finish: {body}")


@pytest.mark.parametrize(
    ("payload", "message", "status"),
    [
        ({"study": "[base\n"}, "study: value '(text)' is invalid; valid: a valid TOML file", 422),
        ({"study": STUDY.replace('"skyhook"', '"nope"')}, "unknown controller 'nope'", 422),
        ({"study": STUDY, "workers": 0}, "workers: value 0 is invalid", 422),
        ({"study": STUDY, "out": "../escape"}, "out: value '../escape' is invalid", 422),
        ({"study": STUDY, "scheduler": "tcp://10.0.0.1:8786"}, "scheduler: value", 422),
        ({"kind": "nope"}, "kind: value 'nope' is invalid; valid: sweep or reproduce", 422),
        ({"study": ""}, "study: value '' is invalid", 422),
    ],
)
def test_bad_study_requests_get_the_cli_line(server, payload, message, status):
    r = httpx.post(f"{server.url}/api/studies", json={"out": "bad", **payload}, timeout=30)
    assert r.status_code == status, r.text
    detail = r.json()["detail"]
    assert message in detail and "\n" not in detail
    assert not (server.results / "bad").exists()  # nothing started


def test_sweep_from_the_api_runs_the_cli_sweep_and_links_its_rows(server):
    import pandas as pd

    with httpx.Client(timeout=30) as c:
        r = c.post(f"{server.url}/api/studies",
                   json={"kind": "sweep", "study": STUDY, "out": "sweeps/two", "workers": 1})  # fmt: skip
        assert r.status_code == 201, r.text
        jid = r.json()["id"]
        assert r.json()["runs"] == 2
        # one study at a time
        again = c.post(f"{server.url}/api/studies", json={"study": STUDY, "out": "sweeps/x"})
        assert again.status_code == 409, again.text
        body, seen = _wait(c, server.url, jid)
        assert body["state"] == "done", body
        assert (body["done"], body["total"]) == (2, 2)
        assert all(d <= t for d, t in seen)  # progress never exceeds the plan
        assert body["folder"] == "sweeps/two" and body["result"] == "sweeps/two/runs.parquet"
        assert body["summary"]["total"] == 2 and body["summary"]["failed"] == 0
        # the result link downloads the sweep's rows
        got = c.get(server.url + body["link"])
        assert got.status_code == 200
        rows = pd.read_parquet(io.BytesIO(got.content)).set_index("controller")
        listed = c.get(f"{server.url}/api/studies").json()["studies"]
        assert [s["id"] for s in listed] == [jid]
        # the same folder again without resume is refused (the CLI's rule, before starting)
        r = c.post(f"{server.url}/api/studies", json={"study": STUDY, "out": "sweeps/two"})
        assert r.status_code == 422 and "resume" in r.json()["detail"]
    assert (server.results / "sweeps" / "two" / "study.toml").read_text() == STUDY
    cli = subprocess.run(
        [sys.executable, "-m", "semiactive", "simulate", "--json", "--vehicle", "paper-sim",
         "--damper", "paper", "--road", "iso8608:class=C,speed=20", "--duration", "1.5",
         "--settle", "0.25", "--seed", "3", "--controller", "skyhook"],
        capture_output=True, text=True, cwd=REPO, timeout=120, check=True,
    )  # fmt: skip
    expected = json.loads(cli.stdout)
    for k in ("rms_body_acc", "rms_susp_travel", "rms_tyre_load", "rms_body_acc_wk"):
        assert rows.loc["skyhook", k] == expected[k]  # same configuration, same code: exact
    assert rows.loc["passive", "rms_body_acc"] != rows.loc["skyhook", "rms_body_acc"]


def test_a_study_stops_and_keeps_what_it_finished(server):
    import pandas as pd

    # four runs of the online DE, one per Dask task: the first ends seconds before the last
    long = (
        STUDY.replace("duration = 1.5", "duration = 20.0").replace("seed = 3\n", "")
        .replace('["passive", "skyhook"]', '["fuzzy-de-pid"]\nseed = [1, 2, 3, 4]')
        + "\n[sweep]\ntask_seconds = 0.05\n"
    )  # fmt: skip
    with httpx.Client(timeout=30) as c:
        r = c.post(f"{server.url}/api/studies", json={"study": long, "out": "sweeps/stopped"})
        assert r.status_code == 201, r.text
        jid = r.json()["id"]
        assert r.json()["runs"] == 4
        end = time.monotonic() + 180
        while (body := c.get(f"{server.url}/api/studies/{jid}").json())["done"] == 0:
            assert body["state"] == "running" and time.monotonic() < end, body
            time.sleep(0.1)
        s = c.post(f"{server.url}/api/studies/{jid}/stop")
        assert s.status_code == 200
        body, _ = _wait(c, server.url, jid, timeout=120)
        assert body["state"] == "stopped", body
        assert c.get(f"{server.url}/api/studies/nope").status_code == 404
    # the finished runs are in runs.parquet (linked), the rest are not
    rows = pd.read_parquet(server.results / body["result"])
    assert 1 <= len(rows) < 4 and rows["error"].isna().all()
    # the sweep's own session (its Dask scheduler and workers) is gone too
    end = time.monotonic() + 30
    while _session(body["pid"]) and time.monotonic() < end:
        time.sleep(0.2)
    assert _session(body["pid"]) == []
