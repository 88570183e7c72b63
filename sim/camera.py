"""The overhead RGB-D camera: intrinsics and extrinsics from config, and TinyRenderer render passes.

Conventions (the README's "The world"): the camera frame is OpenCV's (x right, y down, z
forward); ``T_world_cam`` maps camera coordinates to world coordinates; depth is metric
z along the optical axis (what an RGB-D sensor reports), float32 metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import CameraConfig
from sim.scenes import WorkSurface


@dataclass
class RenderPass:
    rgb: np.ndarray  # (H, W, 3) float64 in [0, 1], the renderer's (linear) shading
    depth: np.ndarray  # (H, W) float32 metres
    segmentation: np.ndarray  # (H, W) int32 body ids, -1 where nothing was drawn


class OverheadCamera:
    """A pinhole camera above the work surface, facing down."""

    def __init__(self, cfg: CameraConfig, surface: WorkSurface):
        self.cfg = cfg
        self.size = cfg.size
        centre = surface.centre
        self.position = np.array([centre[0] + cfg.offset_m[0], centre[1] + cfg.offset_m[1], cfg.height_m])
        self.target = np.array([centre[0] + cfg.target_offset_m[0], centre[1] + cfg.target_offset_m[1], centre[2]])
        self.up = np.asarray(cfg.up, dtype=np.float64)
        f = cfg.size / 2.0 / np.tan(np.deg2rad(cfg.fov_deg) / 2.0)
        # OpenGL pixel i covers NDC (2i/W - 1, 2(i+1)/W - 1): its centre is at i + 0.5 from the edge.
        self.intrinsics = np.array([[f, 0.0, (cfg.size - 1) / 2.0], [0.0, f, (cfg.size - 1) / 2.0], [0.0, 0.0, 1.0]])
        self.T_world_cam = self._extrinsics()

    def _extrinsics(self) -> np.ndarray:
        forward = self.target - self.position
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, down, forward, self.position
        return T

    def view_matrix(self, client) -> list[float]:
        return client.computeViewMatrix(self.position.tolist(), self.target.tolist(), self.up.tolist())

    def projection_matrix(self, client) -> list[float]:
        return client.computeProjectionMatrixFOV(self.cfg.fov_deg, 1.0, self.cfg.near_m, self.cfg.far_m)

    def render(self, client, *, ambient: float, diffuse: float, specular: float,
               light_direction: np.ndarray, light_colour: np.ndarray, shadow: bool) -> RenderPass:
        """One TinyRenderer pass; every lighting argument is passed because they are sticky per client."""
        n = self.size
        _, _, rgba, zbuf, seg = client.getCameraImage(
            n, n, self.view_matrix(client), self.projection_matrix(client),
            renderer=client.ER_TINY_RENDERER, lightDirection=np.asarray(light_direction).tolist(),
            lightColor=np.asarray(light_colour).tolist(), lightDistance=4.0, shadow=int(shadow),
            lightAmbientCoeff=float(ambient), lightDiffuseCoeff=float(diffuse), lightSpecularCoeff=float(specular))
        rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (n, n, 4))[..., :3].astype(np.float64) / 255.0
        return RenderPass(rgb, self.linear_depth(np.reshape(np.asarray(zbuf, dtype=np.float64), (n, n))),
                          np.reshape(np.asarray(seg, dtype=np.int32), (n, n)))

    def linear_depth(self, zbuf: np.ndarray) -> np.ndarray:
        """Metric z from the non-linear depth buffer: z = far*near / (far - (far-near)*d)."""
        near, far = self.cfg.near_m, self.cfg.far_m
        z = far * near / (far - (far - near) * zbuf)
        z[zbuf >= 1.0] = 0.0  # nothing drawn: invalid
        return z.astype(np.float32)

    def metadata(self) -> dict:
        return {"size": self.size, "fov_deg": self.cfg.fov_deg, "near_m": self.cfg.near_m, "far_m": self.cfg.far_m,
                "intrinsics": np.round(self.intrinsics, 6).tolist(),
                "T_world_cam": np.round(self.T_world_cam, 6).tolist()}
