"""bench.lift_votes: the look's second class against what the judge saw carried along."""
from __future__ import annotations

import json

import pytest

from bench.lift_votes import main
from graspall.grasp import second_class_share


def _record(folder, name, seen, carried, **extra):
    (folder / f"{name}.json").write_text(json.dumps({"lifted_seen": seen, "carried_along": carried, **extra}))


def test_attempts_are_flagged_by_the_second_class_share_and_counted_by_what_they_carried(tmp_path):
    sock_astray = [{"garment": "sock", "basket": "tie", "inside": 1.0, "landed": True}]
    own_kind = [{"garment": "skirt", "basket": "skirt", "inside": 1.0, "landed": True}]
    _record(tmp_path, "a0", {"tie": 700, "sock": 300}, sock_astray)  # 30%: flagged, rightly
    _record(tmp_path, "a1", {"skirt": 960, "tie": 40}, sock_astray)  # 4%: missed at 5%
    _record(tmp_path, "a2", {"skirt": 5000}, own_kind)  # one class: the look cannot tell
    _record(tmp_path, "a3", {"top": 900, "hat": 100}, [])  # 10%: a false alarm
    _record(tmp_path, "a4", None, None)  # nothing held: not looked at
    out = main([f"run={tmp_path}", "--shares", "0.05", "0.2", "--out", str(tmp_path / "out.json")])
    run = out["runs"]["run"]
    assert (run["attempts"], run["looked"], run["missorting"], run["harmless"], run["clean"]) == (5, 4, 2, 1, 1)
    assert run["flagged"]["0.05"] == {"missorting": 1, "harmless": 0, "clean": 1}
    assert run["flagged"]["0.2"] == {"missorting": 1, "harmless": 0, "clean": 0}
    assert json.loads((tmp_path / "out.json").read_text())["runs"]["run"]["flagged"] == run["flagged"]
    assert second_class_share({"a": 3}.values()) == 0.0 and second_class_share({"a": 3, "b": 1}.values()) == 0.25


def test_a_run_that_set_garments_down_is_refused(tmp_path):
    _record(tmp_path, "a0", {"tie": 700, "sock": 300}, [], set_down_from="tie")
    with pytest.raises(SystemExit, match="set garments down"):
        main([f"run={tmp_path}", "--out", str(tmp_path / "out.json")])
