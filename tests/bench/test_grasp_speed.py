"""bench.grasp_speed refuses a bad override before any scene is made, and writes nothing."""
from __future__ import annotations

from bench.grasp_speed import main


def test_a_bad_override_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "speed.json"
    assert main(["--set", "world.scene.mesh_spacing_scale={cape: 1.5}", "--out", str(out)]) == 2
    assert "scene.mesh_spacing_scale.cape" in capsys.readouterr().err
    assert not out.exists()
