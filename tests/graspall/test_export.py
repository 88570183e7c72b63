"""ONNX export: the exported graph predicts what the checkpoint does, carries its config and classes, and an
``.onnx`` file stands wherever a checkpoint does (the same trial attempts on the same seeds)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from graspall.dataset import MiggDataset
from graspall.export import export, load_onnx, main as export_main
from graspall.model import CheckpointError, load_model
from graspall.model.inputs import prepare, to_tensors


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("onnx")
    return {name: export(ckpt, out / f"{name}.onnx") for name, ckpt in
            (("graspall", "checkpoints/graspall.pt"), ("two_stream", "checkpoints/baselines/two_stream.pt"))}


@pytest.mark.parametrize("name, checkpoint", [("graspall", "checkpoints/graspall.pt"),
                                              ("two_stream", "checkpoints/baselines/two_stream.pt")])
def test_the_exported_model_predicts_what_the_checkpoint_predicts_in_every_light(exported, tiny_dataset, name, checkpoint):
    torch_model, cfg, _ = load_model(checkpoint)
    onnx_model, onnx_cfg, payload = load_onnx(exported[name])
    assert onnx_cfg == cfg and payload["categories"] == MiggDataset(tiny_dataset, "all").categories
    agree = pixels = 0
    worst = 0.0
    for group in MiggDataset(tiny_dataset, "all").groups():
        frames = [prepare(rgb, group.depth, cfg.model.input_size, cfg.model.depth_scale_m) for rgb in group.rgb]
        rgb, depth = to_tensors(np.stack([f[0] for f in frames]), np.stack([f[1] for f in frames]))
        with torch.no_grad():
            a = torch_model(rgb, depth)
        b = onnx_model(rgb, depth)  # every illumination level of the scene, one batch
        worst = max(worst, float((a - b).abs().max()))
        agree += int((a.argmax(1) == b.argmax(1)).sum())
        pixels += a.argmax(1).numel()
    assert agree / pixels >= 0.999 and worst <= 1e-3, (agree / pixels, worst)


def test_each_batch_size_runs_a_graph_fixed_to_it_that_predicts_what_the_files_graph_does(exported):
    from graspall.export import FIXED_BATCH_SESSIONS
    model, cfg, _ = load_onnx(exported["graspall"])
    s = cfg.model.input_size
    gen = torch.Generator().manual_seed(0)
    sizes = list(range(1, FIXED_BATCH_SESSIONS + 3))  # more sizes than get a graph of their own
    for batch in sizes:
        rgb, depth = torch.rand(batch, 3, s, s, generator=gen), torch.rand(batch, 2, s, s, generator=gen)
        feed = {k: v.numpy() for k, v in (("rgb", rgb), ("depth", depth)) if k in model.inputs}
        dynamic = model.session.run(["logits"], feed)[0]
        got = model(rgb, depth).numpy()
        assert got.shape == dynamic.shape and np.abs(got - dynamic).max() <= 1e-4, batch
    assert sorted(model.by_batch) == sizes[:FIXED_BATCH_SESSIONS]
    assert model.session_for(max(sizes) + 1) is model.session  # the rest run the file's own graph


def test_an_onnx_file_is_inference_only_and_must_carry_its_metadata(exported, tmp_path, capsys):
    with pytest.raises(CheckpointError, match="inference only"):
        load_model(exported["graspall"])
    import onnx
    bare = onnx.load(str(exported["graspall"]))
    del bare.metadata_props[:]
    onnx.save(bare, str(tmp_path / "bare.onnx"))
    with pytest.raises(CheckpointError, match="metadata"):
        load_onnx(tmp_path / "bare.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(CheckpointError, match="not a loadable ONNX model"):
        load_onnx(tmp_path / "junk.onnx")
    assert export_main(["--checkpoint", "checkpoints/graspall.pt", "--out", str(tmp_path / "model.pt")]) == 2
    assert "expected a .onnx" in capsys.readouterr().err


def test_run_sim_with_the_exported_model_gives_the_checkpoints_attempts(exported, tmp_path, reference_trials):
    import run_sim
    args = ["--trials", "1", "--rounds", "1", "--workers", "1", "--perception", str(exported["graspall"])]
    assert run_sim.main(args + ["--out", str(tmp_path / "onnx")]) == 0
    pt, ox = ((d / "attempts.csv").read_text() for d in (reference_trials, tmp_path / "onnx"))  # the checkpoint's run
    assert pt == ox and pt.count("\n") == 4
    summary = json.loads((tmp_path / "onnx" / "summary.json").read_text())
    assert summary["perception"].endswith("graspall.onnx")
