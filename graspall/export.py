"""ONNX export and an ONNX Runtime model: ``python -m graspall.export --checkpoint CKPT --out model.onnx``.

The exported graph is the inference path only: for GraspALL the PLC's hard curve choice (the
argmin over the curves that have library features) and the response libraries as constants;
the training-only branches (luminance alignment, the edge decoder) are not in it. Input
``rgb`` (B, 3, S, S) in [0, 1] and ``depth`` (B, 2, S, S) as ``graspall.model.inputs``
encodes it, S the model's input size; output ``logits`` (B, K, S, S). The checkpoint's
config, class names and training step travel in the ONNX metadata, so an ``.onnx`` file can
stand wherever a command takes a checkpoint (``load_predictor``): run_sim.py --perception,
run_real.py --checkpoint, graspall.evaluate --checkpoint, bench.category_decision.

onnx and onnxruntime are the optional ``deploy`` extra; nothing here is imported by the
rest of ``graspall`` until an ``.onnx`` path is given.
"""
from __future__ import annotations

import argparse
import inspect
import json
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from graspall.config import ConfigError, from_dict, to_dict
from graspall.dataset import check_writable
from graspall.model import CheckpointError, load_model
from graspall.model.config import ExperimentConfig

OPSET = 17
META_CONFIG, META_CATEGORIES, META_STEP, META_SOURCE = ("graspall.config", "graspall.categories", "graspall.step",
                                                         "graspall.source")


def _deploy_modules():
    try:
        import onnx
        import onnxruntime
    except ImportError as exc:
        raise CheckpointError(f"ONNX needs the deploy extra: pip install -e \".[deploy]\" ({exc})") from None
    return onnx, onnxruntime


def export_model(model: nn.Module, cfg: ExperimentConfig, categories: list[str], out: str | Path,
                 step: int = 0, source: str = "") -> Path:
    """Write ``model`` (in eval mode) as ONNX with its config, classes and step in the metadata."""
    onnx, _ = _deploy_modules()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model = model.eval()
    s = cfg.model.input_size
    example = (torch.rand(1, 3, s, s), torch.zeros(1, 2, s, s))
    batch = {0: "batch"}
    kwargs: dict[str, Any] = {"input_names": ["rgb", "depth"], "output_names": ["logits"], "opset_version": OPSET,
                              "dynamic_axes": {"rgb": batch, "depth": batch, "logits": batch}}
    if "dynamo" in inspect.signature(torch.onnx.export).parameters:
        # The tracing exporter: the libraries' fill state, a Python branch at inference, is a constant of a
        # trained model and is traced as one (torch.export refuses to guard on a buffer's value).
        kwargs["dynamo"] = False
    tmp = out.with_suffix(".onnx.tmp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's notes on constants and the exporter's deprecation
        with torch.no_grad():
            torch.onnx.export(model, example, str(tmp), **kwargs)
    graph = onnx.load(str(tmp))
    for key, value in ((META_CONFIG, json.dumps(to_dict(cfg))), (META_CATEGORIES, json.dumps(list(categories))),
                       (META_STEP, str(step)), (META_SOURCE, source)):
        graph.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(graph)
    onnx.save(graph, str(tmp))
    tmp.replace(out)  # never a half-written model under the real name
    return out


def export(checkpoint: str | Path, out: str | Path) -> Path:
    """Export a checkpoint (GraspALL or a baseline)."""
    model, cfg, payload = load_model(checkpoint)
    return export_model(model, cfg, payload["categories"], out, int(payload.get("step", 0)), Path(checkpoint).name)


def session_options(threads: int | None = None):
    """ONNX Runtime's options as the project runs a model: ``threads`` intra-op threads (default: torch's), one
    inter-op thread, no spin-waiting between runs (spinning threads fight torch's own, the resize and the mask
    upsampling around the network, for the cores; off, a 256 x 256 frame's p90 drops from 28 to 8 ms)."""
    _, ort = _deploy_modules()
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads or torch.get_num_threads()
    opts.inter_op_num_threads = 1
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return opts


FIXED_BATCH_SESSIONS = 4  # batch sizes that get a graph of their own; any other runs the dynamic one


def with_fixed_batch(proto, batch: int):
    """A copy of an exported model (an ``onnx.ModelProto``) whose inputs and outputs have ``batch`` rows
    instead of a free batch axis.

    ONNX Runtime can then fold the shape arithmetic the tracer left in the graph (the attentions'
    reshapes, the PLC's indexing) into constants: a 256 x 256 frame of the shipped GraspALL took
    8.21 ms instead of 8.75 (``bench.model_speed``, back to back), the logits the same to about 1e-6.
    """
    fixed = type(proto)()
    fixed.CopyFrom(proto)
    for value in list(fixed.graph.input) + list(fixed.graph.output):
        dim = value.type.tensor_type.shape.dim[0]
        dim.ClearField("dim_param")
        dim.dim_value = batch
    return fixed


class OnnxModel:
    """An exported model run by ONNX Runtime, called like the torch model: (rgb, depth) tensors -> logits.

    The file's graph takes any batch size; the first few batch sizes a caller uses (one frame, the
    loop's eight turns) each get a session of the same graph fixed to that size, which runs faster.
    """

    def __init__(self, path: str | Path, threads: int | None = None):
        onnx, _ = _deploy_modules()
        self.path, self.threads = Path(path), threads
        try:
            self.proto = onnx.load(str(self.path))
            self.session = self._session_of(self.proto.SerializeToString())
        except Exception as exc:  # onnx and onnxruntime raise their own types for a missing or corrupt file
            raise CheckpointError(f"{self.path}: not a loadable ONNX model ({type(exc).__name__}: {exc})") from exc
        self.metadata = dict(self.session.get_modelmeta().custom_metadata_map)
        self.inputs = [i.name for i in self.session.get_inputs()]  # RGB only: the exporter drops the unused depth
        self.by_batch: dict[int, Any] = {}

    def _session_of(self, model_bytes: bytes):
        _, ort = _deploy_modules()
        return ort.InferenceSession(model_bytes, session_options(self.threads), providers=["CPUExecutionProvider"])

    def session_for(self, batch: int):
        """The session that runs ``batch`` frames: one fixed to that size where there is room, else the dynamic one."""
        if batch not in self.by_batch:
            if len(self.by_batch) >= FIXED_BATCH_SESSIONS:
                return self.session
            self.by_batch[batch] = self._session_of(with_fixed_batch(self.proto, batch).SerializeToString())
        return self.by_batch[batch]

    def __call__(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        given = {"rgb": rgb, "depth": depth}
        feed = {k: given[k].numpy().astype(np.float32, copy=False) for k in self.inputs}
        out = self.session_for(int(rgb.shape[0])).run(["logits"], feed)[0]
        return torch.from_numpy(out)

    def eval(self) -> "OnnxModel":
        return self

    def parameters_count(self) -> int:
        """Weights in the graph (its initializers)."""
        return int(sum(np.prod(t.dims) for t in self.proto.graph.initializer))


def load_onnx(path: str | Path, threads: int | None = None) -> tuple[OnnxModel, ExperimentConfig, dict[str, Any]]:
    """The ONNX Runtime model, its config and a checkpoint-like payload (categories, step) from the metadata."""
    from graspall.config import project_path
    path = project_path(path)
    if not path.is_file():
        raise CheckpointError(f"model not found: {path}")
    model = OnnxModel(path, threads)
    missing = [k for k in (META_CONFIG, META_CATEGORIES) if k not in model.metadata]
    if missing:
        raise CheckpointError(f"{path}: no {missing} in its metadata; export it with python -m graspall.export")
    try:
        cfg = from_dict(ExperimentConfig, json.loads(model.metadata[META_CONFIG])).validate()
    except (ConfigError, ValueError) as exc:
        raise CheckpointError(f"{path}: its {META_CONFIG} metadata is not a valid config ({exc})") from exc
    payload = {"categories": json.loads(model.metadata[META_CATEGORIES]),
               "step": int(model.metadata.get(META_STEP, 0) or 0), "onnx": True}
    return model, cfg, payload


def load_predictor(path: str | Path, threads: int | None = None):
    """What inference needs from a ``.pt`` checkpoint or an exported ``.onnx``: (model, config, payload)."""
    if Path(path).suffix == ".onnx":
        return load_onnx(path, threads)
    return load_model(path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m graspall.export", description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, help="a .pt checkpoint (GraspALL or a baseline)")
    ap.add_argument("--out", required=True, help="the .onnx file to write")
    args = ap.parse_args(argv)
    if Path(args.out).suffix != ".onnx":
        print(f"error: --out {args.out}: expected a .onnx file name", file=sys.stderr)
        return 2
    try:
        check_writable(Path(args.out).parent, "--out")  # before the export's work
        out = export(args.checkpoint, args.out)
    except (CheckpointError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
