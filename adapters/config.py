"""Configuration of the three-stage adaptation (configs/adapt.yaml), with validation.

Defaults are the reference settings (docs/adaptation.md): FDA band L = 0.01,
entropy ita = 2 at weight 0.005, pseudo-label thresholds at the 66th percentile capped at 0.9.
Step counts and learning rates are this project's (small CPU networks, fine-tuned from a
trained checkpoint, not DeepLab-v2 from ImageNet).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from graspall.config import check_seed, require

STAGES = ("synthetic", "mixed", "real")  # the paper's: synthetic only; synthetic and real; real


@dataclass
class FdaConfig:
    L: float = 0.01  # low-frequency band; 0.05 and 0.09 are the other two of multi-band transfer
    # Restyle each source image with a target image of about its own luminance: the swapped
    # amplitude includes DC (the mean brightness), so a random pairing would move a night
    # frame to daylight and erase the illumination ladder the model learns from. Our choice.
    match_luminance: bool = True
    match_window: int = 8  # the target is drawn from this many of the nearest in luminance


@dataclass
class EntropyConfig:
    ita: float = 2.0  # Charbonnier exponent


@dataclass
class PseudoConfig:
    percentile: float = 66.0  # per-class confidence threshold
    cap: float = 0.9  # thresholds never exceed this
    # Checkpoints whose softmax outputs are averaged for the labels (multi-band transfer: the
    # models adapted with L = 0.01, 0.05, 0.09). Empty: the model at the end of stage 'mixed'.
    band_models: list[str] = field(default_factory=list)


@dataclass
class DepthConfig:
    # TSD-En (graspall.depth.enhance_depth: bilateral smoothing, then edge-aware hole filling) on every
    # depth frame the adapted model sees: source, target, and in use (the adapted checkpoint says so).
    # A real sensor's depth has holes and range noise that the simulator's never has; measured on the
    # real-like domain, they are most of what the shift costs (docs/adaptation.md).
    enhance: bool = True


@dataclass
class StageConfig:
    steps: int = 300  # 0 skips the stage
    lr: float = 3e-4  # peak; poly decay (power 0.9) over the stage, as the reference
    source_weight: float = 1.0  # the model's own training losses on FDA-restyled source groups
    entropy_weight: float = 0.0  # entropy minimisation on target frames
    pseudo_weight: float = 0.0  # cross-entropy on target frames against pseudo-labels


@dataclass
class MixedStageConfig(StageConfig):
    entropy_weight: float = 0.005  # the reference weight against the supervised loss


@dataclass
class RealStageConfig(StageConfig):
    lr: float = 2e-4
    entropy_weight: float = 0.005
    pseudo_weight: float = 1.0


@dataclass
class StagesConfig:
    # One class per stage so that a YAML overriding one key keeps that stage's other defaults.
    synthetic: StageConfig = field(default_factory=StageConfig)
    mixed: MixedStageConfig = field(default_factory=MixedStageConfig)
    real: RealStageConfig = field(default_factory=RealStageConfig)


@dataclass
class AdaptTrainConfig:
    batch_size: int = 12  # source groups per step
    target_batch_size: int = 12  # target frames per step
    weight_decay: float = 5e-4
    seed: int = 0
    checkpoint_every: int = 100
    log_every: int = 25
    flip: bool = True
    threads: int = 2


@dataclass
class AdaptConfig:
    depth: DepthConfig = field(default_factory=DepthConfig)
    fda: FdaConfig = field(default_factory=FdaConfig)
    entropy: EntropyConfig = field(default_factory=EntropyConfig)
    pseudo: PseudoConfig = field(default_factory=PseudoConfig)
    stages: StagesConfig = field(default_factory=StagesConfig)
    train: AdaptTrainConfig = field(default_factory=AdaptTrainConfig)

    def stage(self, name: str) -> StageConfig:
        return getattr(self.stages, name)

    def validate(self) -> "AdaptConfig":
        require(0.0 <= self.fda.L < 0.5, "fda.L", f"must be in [0, 0.5), got {self.fda.L}")
        require(self.fda.match_window >= 1, "fda.match_window", f"must be at least 1, got {self.fda.match_window}")
        require(self.entropy.ita > 0, "entropy.ita", f"must be positive, got {self.entropy.ita}")
        require(0.0 <= self.pseudo.percentile <= 100.0, "pseudo.percentile",
                f"must be in [0, 100], got {self.pseudo.percentile}")
        require(0.0 < self.pseudo.cap <= 1.0, "pseudo.cap", f"must be in (0, 1], got {self.pseudo.cap}")
        for name in STAGES:
            s = self.stage(name)
            require(s.steps >= 0, f"stages.{name}.steps", f"must be >= 0, got {s.steps}")
            require(s.lr > 0, f"stages.{name}.lr", f"must be positive, got {s.lr}")
            for key in ("source_weight", "entropy_weight", "pseudo_weight"):
                require(getattr(s, key) >= 0, f"stages.{name}.{key}", f"must be >= 0, got {getattr(s, key)}")
            require(s.source_weight + s.entropy_weight + s.pseudo_weight > 0, f"stages.{name}",
                    "every loss weight is 0: the stage would train nothing")
        require(self.stages.synthetic.pseudo_weight == 0 and self.stages.mixed.pseudo_weight == 0,
                "stages.synthetic.pseudo_weight", "pseudo-labels exist only in stage 'real'")
        require(self.stages.synthetic.entropy_weight == 0, "stages.synthetic.entropy_weight",
                "stage 'synthetic' sees no target frames (use stage 'mixed' for entropy)")
        t = self.train
        check_seed(t.seed, "train.seed")
        for key in ("batch_size", "target_batch_size", "checkpoint_every", "log_every", "threads"):
            require(getattr(t, key) >= 1, f"train.{key}", f"must be at least 1, got {getattr(t, key)}")
        return self
