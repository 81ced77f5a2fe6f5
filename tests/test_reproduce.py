"""``formation-env reproduce``: resumable, atomic, an index beside the thesis's claims."""

from __future__ import annotations

import json

import pytest

from formation_env.config import load_config
from formation_env.experiments import reproduce as reproduce_module
from formation_env.experiments.reproduce import ABLATION, UnknownExperimentError, reproduce


def test_reproduce_runs_once_then_resumes(tmp_path):
    out = tmp_path / "thesis"
    index = reproduce(out, only=["basic_4"], progress=False)
    metrics = out / "basic_4" / "metrics.json"
    stamp = metrics.stat().st_mtime_ns
    text = index.read_text()
    assert "[basic_4](#basic_4)" in text and "Fig. 10-12" in text and "basic_4/perceived_errors.png" in text
    assert not (out / "extraction").exists()  # only what was asked for
    reproduce(out, only=["basic_4"], progress=False)
    assert metrics.stat().st_mtime_ns == stamp  # complete results are not recomputed
    # An interrupted run leaves only a hidden temporary directory, which is not a result.
    (out / ".extraction.tmp-123").mkdir()
    reproduce(out, only=["basic_4"], progress=False)
    assert "[extraction]" not in (out / "index.md").read_text()


def test_unknown_experiment_is_named(tmp_path):
    out = tmp_path / "thesis"
    with pytest.raises(UnknownExperimentError, match=r"^only: unknown experiment names \['nope'\]") as info:
        reproduce(out, only=["nope", "basic_4"], progress=False)
    assert info.value.unknown == ["nope"]
    assert {"basic_4", "ablation", "ablation/none_deadzone"} <= set(info.value.known)
    assert not out.exists()  # checked before anything is created


def test_ablation_separates_estimator_and_dead_zone():
    labels = {(a.options.get("estimator"), a.options.get("v_min")) for a in ABLATION}
    for estimator in (None, "appendix", "corrected"):
        assert {(estimator, 0.02), (estimator, 0.0)} <= labels


def test_config_and_ablation_options_reach_the_controller(tmp_path, monkeypatch):
    """``estimator_mismatch`` runs with its config's policy and options (appendix estimator,
    c2 = 2.9, dead zone on: the drift stops), an ablation row with its own (dead zone off: it
    drifts on). The scenario is cut to 20 s by patching what reproduce loads, not the path the
    options take to the controller; drift is measured over the last 10 s."""

    def short(name):
        return load_config(name, overrides=["world.max_time=20"])

    monkeypatch.setattr(reproduce_module, "thesis_experiments", lambda: [short("thesis/estimator_mismatch")])
    monkeypatch.setattr(reproduce_module, "load_config", short)
    out = tmp_path / "thesis"
    index = reproduce(out, only=["estimator_mismatch", "ablation/appendix_nodeadzone"], progress=False)
    own = json.loads((out / "estimator_mismatch" / "metrics.json").read_text())
    row = json.loads((out / "ablation" / "appendix_nodeadzone" / "metrics.json").read_text())
    appendix = {"estimator": "appendix", "c2": 2.9}  # configs/thesis/estimator_mismatch.yaml
    assert own["policy"] == {"name": "thesis-estimator", "options": {**appendix, "v_min": 0.02}}
    assert row["policy"] == {"name": "thesis-estimator", "options": {**appendix, "v_min": 0.0}}
    assert own["centroid"]["drift_speed"] < 1e-9
    assert row["centroid"]["drift_speed"] > 1e-3
    assert (
        'Policy: `thesis-estimator` {"estimator": "appendix", "c2": 2.9, "v_min": 0.02}' in index.read_text()
    )
