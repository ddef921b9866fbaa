"""The worker: a task's runs from a spec validated once, never once per task."""

import copy
import json

import pytest
from sweep_specs import short_spec

from ehservo.sweep import SpecError, SweepSpec, load_spec, run_batch, worker


def _count_specs(monkeypatch):
    n = [0]
    orig = SweepSpec.__init__

    def init(self, *a, **k):
        n[0] += 1
        orig(self, *a, **k)

    monkeypatch.setattr(SweepSpec, "__init__", init)
    return n


def test_a_validated_spec_is_not_built_again_by_its_tasks(monkeypatch):
    s = load_spec(short_spec(sweep={"runs": 2, "controller": "linear"}))
    n = _count_specs(monkeypatch)
    rows = run_batch(s, [0]) + run_batch(s, [1])
    assert n[0] == 0 and [r["status"] for r in rows] == ["ok", "ok"]


def test_a_dict_spec_is_validated_once_per_process_not_per_task(monkeypatch):
    s = load_spec(short_spec(sweep={"runs": 2, "controller": "linear"}))
    doc = json.loads(s.canonical())
    worker._validated_text.cache_clear()
    n = _count_specs(monkeypatch)
    a = run_batch(doc, [0]) + run_batch(copy.deepcopy(doc), [1])
    assert n[0] == 1
    b = run_batch(s, [0, 1])  # the same rows as from the client's spec, to the bit
    assert [json.dumps(r, sort_keys=True) for r in a] == [json.dumps(r, sort_keys=True)
                                                          for r in b]


def test_a_bad_dict_spec_is_refused_every_time():
    bad = short_spec(plant={"beta": {"uniform": [2.0, 1.0]}})
    for _ in range(2):
        with pytest.raises(SpecError, match=r"\[plant\] beta"):
            run_batch(bad, [0])
