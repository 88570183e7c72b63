"""Model and training configuration: one YAML picks GraspALL, a baseline or an ablation.

Defaults follow the paper (N = 12 curves, R = 256 points, EMA alpha = 0.05); every choice
the paper leaves open is a field here with a comment saying what was chosen and why.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from graspall.config import ConfigError, check_seed

ARCHITECTURES = ("graspall", "rgb", "early-fusion", "two-stream")
PLC_MODES = ("learned", "none", "histogram-mean")  # "none": one fixed slot (ablation Model-1)
CURVE_INITS = ("ladder", "random")
STRUCTURE_SOURCES = ("library", "library+live")


@dataclass
class ModelConfig:
    architecture: str = "graspall"  # one of ARCHITECTURES
    num_classes: int = 10  # background + categories; filled from the dataset by the trainer
    input_size: int = 128  # the network works at this square size; frames are resized in and logits out
    width: int = 16  # channels of the first encoder stage; stages use 1x, 2x, 4x, 4x
    # --- PLC (Sec. 3.1, Suppl. Sec. 2) ---
    plc: str = "learned"
    curves: int = 12  # N
    curve_points: int = 256  # R: histogram bins and curve sampling points
    temperature: float = 0.02  # tau of the soft assignment; distances are mean |CDF - curve| in [0, 1]
    # "ladder": curve n starts as the luminance CDF of a grey level on a geometric ladder 4..200, so the
    # bank spans dark to bright from step one; "random": near-uniform curves (used to test learning).
    curve_init: str = "ladder"
    # --- response libraries (Eq. 4) ---
    ema_alpha: float = 0.05
    library_size: int = 8  # slots are (4*width, s, s) maps, resized to the bottleneck when read
    use_lrl: bool = True  # ablation Model-2 when false
    use_srl: bool = True  # ablation Model-3 when false
    # "library": the segmentation's structural stream attends only to M_S (the paper read literally);
    # "library+live": to M_S and to this frame's depth-derived structure feature, so the depth that the
    # frame carries is used at inference (our default: in the dark, RGB alone has too little to go on).
    structure_source: str = "library+live"
    # Ours, off by default (the paper's model): add the depth encoder's H/2..H/8 stages to the
    # segmentation decoder's skips, so fine-scale depth reaches the mask. On in the shipped configs/graspall.yaml;
    # configs/models/graspall_paper.yaml is the paper's model as written.
    depth_skips: bool = False
    heads: int = 4  # heads of the channel-wise (transposed) attention
    # --- losses ---
    w_ce: float = 1.0
    # CE class weights (median frequency / frequency) ** class_balance from the training masks: the
    # background is ~91% of the pixels and a glove 0.1%, so plain CE (0) barely learns the small garments.
    class_balance: float = 0.5
    w_align: float = 1.0  # L1 of the luminance alignment I_n -> I_max
    w_sc: float = 0.1  # L_sc (ablation Model-4 at 0)
    w_bce: float = 0.5  # L_bce on the Canny map of I_max (ablation Model-5 at 0)
    w_retinex: float = 0.5  # decomposition losses on the (I_n, I_max) pair
    canny_low: int = 50
    canny_high: int = 150
    depth_scale_m: float = 0.1  # depth enters as height above the frame's median depth in this unit

    def validate(self) -> "ModelConfig":
        choices = {"architecture": ARCHITECTURES, "plc": PLC_MODES, "curve_init": CURVE_INITS,
                   "structure_source": STRUCTURE_SOURCES}
        for key, allowed in choices.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(f"model.{key}: '{getattr(self, key)}' is not one of {list(allowed)}")
        if self.input_size % 16:
            raise ConfigError(f"model.input_size: {self.input_size} must be a multiple of 16 (four stride-2 stages)")
        if 256 % self.curve_points:
            raise ConfigError(f"model.curve_points: {self.curve_points} must divide 256")
        if (4 * self.width) % self.heads:
            raise ConfigError(f"model.heads: {self.heads} must divide the bottleneck width {4 * self.width}")
        for key in ("curves", "num_classes", "width", "library_size"):
            if getattr(self, key) < 1:
                raise ConfigError(f"model.{key}: must be at least 1, got {getattr(self, key)}")
        if not 0.0 < self.ema_alpha <= 1.0:
            raise ConfigError(f"model.ema_alpha: {self.ema_alpha} must be in (0, 1]")
        if self.temperature <= 0:
            raise ConfigError(f"model.temperature: {self.temperature} must be positive")
        return self


@dataclass
class TrainConfig:
    steps: int = 6000
    batch_size: int = 16
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    checkpoint_every: int = 500  # steps between resumable checkpoints
    log_every: int = 25  # steps between CSV rows
    flip: bool = True  # random horizontal/vertical flips, the same for the whole group
    transpose: bool = False  # random transposes: with the flips, all 8 right-angle turns and mirrors
    crop_min: float = 1.0  # random square crops of this fraction of the frame side up to the whole (1 = none)
    patch: int = 0  # train on random patch x patch windows of the frames at model.input_size, unscaled (0 = whole)
    depth_enhance: bool = False  # TSD-En on the depth input (Suppl. Sec. 5)
    threads: int = 2  # torch CPU threads


@dataclass
class ExperimentConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def validate(self) -> "ExperimentConfig":
        self.model.validate()
        if self.train.steps < 1 or self.train.batch_size < 1:
            raise ConfigError("train.steps and train.batch_size must be at least 1")
        check_seed(self.train.seed, "train.seed")
        if not 0.2 <= self.train.crop_min <= 1.0:
            raise ConfigError(f"train.crop_min: {self.train.crop_min} must be in [0.2, 1] (a fraction of the frame side)")
        patch, size = self.train.patch, self.model.input_size
        if patch and not (16 <= patch <= size and patch % 16 == 0):
            raise ConfigError(f"train.patch: {patch} must be 0 (whole frames) or a multiple of 16 from 16 to "
                              f"model.input_size ({size})")
        if patch and self.train.crop_min < 1.0:
            raise ConfigError("train.patch and train.crop_min < 1 exclude each other: a patch keeps the frame's "
                              "scale, a crop rescales it")
        return self
