"""tune --resume never lets optuna unpickle CMA-ES state that this user's robosquad did
not write: a study made under another key, or one whose stored optimizer was replaced by
a pickle that would create a marker file, is refused (exit 2) and the marker never
appears; the user's own studies resume as before."""

from __future__ import annotations

import json
import pickle
import sqlite3

import pytest
import yaml

from robosquad.cli import main as cli_main
from robosquad.tune import DB_NAME, TuneStoreError, load_tune, run_tune

from .test_tune import spec_data, trials_of


class _Marker:
    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def _cma(**kw):
    return spec_data(trials=kw.pop("trials", 9), steps=30, seeds={"train": 1, "held_out": 1},
                     sampler={"kind": "cmaes", "seed": 2, "startup_trials": 1}, **kw)


def test_a_study_signed_under_another_key_is_not_resumed(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "theirs"))
    out = tmp_path / "o"
    run_tune(load_tune(_cma()), out, workers=1, report=False)
    _, trials = trials_of(out)
    # the optimizer is stored in the study once a generation is done
    assert any("cma:optimizer:0" in t.system_attrs
               for t in trials_of(out)[0].get_trials())
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "mine"))
    bigger = load_tune(_cma(trials=11))
    with pytest.raises(TuneStoreError, match="CMA-ES sampler state.*pickle"):
        run_tune(bigger, out, workers=1, resume=True, report=False)
    assert trials_of(out)[1] == trials  # nothing run, nothing added
    # under the key that made it, it continues
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "theirs"))
    res = run_tune(bigger, out, workers=1, resume=True, report=False)
    assert res.new == 2


def test_a_crafted_optimizer_pickle_is_refused_and_runs_nothing(tmp_path, monkeypatch,
                                                                capsys):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(_cma()))
    out = tmp_path / "o"
    assert cli_main(["tune", str(spec), "--out", str(out), "--workers", "1"]) == 0
    marker = tmp_path / "marker"
    payload = pickle.dumps(_Marker(str(marker))).hex()
    probe = tmp_path / "probe"  # the payload is real: unpickling it creates the file
    pickle.loads(bytes.fromhex(pickle.dumps(_Marker(str(probe))).hex())).close()
    assert probe.exists()
    with sqlite3.connect(out / DB_NAME) as db:
        n = db.execute("UPDATE trial_system_attributes SET value_json = ? "
                       "WHERE key = 'cma:optimizer:0'", (json.dumps(payload),)).rowcount
    assert n >= 1
    capsys.readouterr()
    spec6 = tmp_path / "spec6.yaml"
    spec6.write_text(yaml.safe_dump(_cma(trials=11)))
    rc = cli_main(["tune", str(spec6), "--out", str(out), "--workers", "1", "--resume"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "CMA-ES sampler state" in err and str(out / DB_NAME) in err
    assert not marker.exists()


def test_tpe_studies_need_no_key(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    run_tune(load_tune(spec_data(trials=2)), tmp_path / "o", workers=1, report=False)
    assert not (tmp_path / "state").exists()
