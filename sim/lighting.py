"""Illumination and the camera's response: light ladders, colour temperature, rendering, sensor degradation.

Light is controlled in the renderer: intensity through the ambient and diffuse
coefficients, direction, and colour temperature as the light colour. TinyRenderer's
shading is linear in those coefficients (ambient*c + shadow*(diffuse*n.l + spec)*c*colour),
so each group renders one ambient pass at unit coefficient and one direct pass per
setting and scales them in floating point: the same image the renderer would draw with
the scaled coefficients, without its uint8 rounding at low light. TinyRenderer leaves
the ambient term untinted; real ambient light comes from the same lamp, so the ambient
pass is multiplied by the light colour here.

The sensor then does what a real camera does to a dark scene (``degrade``): partial
auto-exposure up to an ISO ceiling, shot and read noise, quantisation before gain,
black-level crush and a fixed white balance, then gamma encoding to uint8.
``record`` is the whole camera pipeline every caller uses: the lens (``sim.optics``:
vignetting, blur), the sensor, the tone curve and JPEG compression where the config
turns them on (the real-like domain); with them off it is exactly ``degrade``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from graspall.imaging import luminance
from sim.camera import OverheadCamera, RenderPass
from sim.config import LightingConfig, OpticsConfig, SensorConfig, SimConfig
from sim.optics import filmic, jpeg_round_trip, lens


def temperature_rgb(kelvin: float) -> np.ndarray:
    """Approximate linear RGB of a black body at ``kelvin`` (Helland's fit), max channel 1."""
    t = np.clip(kelvin, 1000.0, 40000.0) / 100.0
    r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
    g = 99.4708025861 * np.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5177312231 * np.log(t - 10) - 305.0447927307)
    srgb = np.clip(np.array([r, g, b]) / 255.0, 0.0, 1.0)
    lin = srgb ** 2.2  # the fit is in display space
    return lin / lin.max()


@dataclass
class IlluminationSetting:
    """One light setting of a group; ``intensity`` scales ambient and diffuse together."""
    intensity: float
    ambient: float  # renderer ambient coefficient at unit intensity
    diffuse: float  # renderer diffuse coefficient at unit intensity
    specular: float
    direction: tuple[float, float, float]  # unit vector towards the light
    temperature_k: float
    shadows: bool

    def metadata(self) -> dict:
        d = asdict(self)
        return {k: (round(v, 6) if isinstance(v, float) else [round(x, 5) for x in v] if isinstance(v, tuple) else v)
                for k, v in d.items()}


def _direction(azimuth: float, elevation: float) -> tuple[float, float, float]:
    ce = np.cos(elevation)
    return (float(ce * np.cos(azimuth)), float(ce * np.sin(azimuth)), float(np.sin(elevation)))


def sample_ladder(cfg: LightingConfig, rng: np.random.Generator) -> list[IlluminationSetting]:
    """K settings from brightest to darkest sharing one light placement with small wobbles.

    Intensities are spaced evenly in ``intensity ** (1 / spacing_exponent)``; with the
    camera's partial auto-exposure lifting the middle of the ladder, an exponent of 3
    spreads the images about evenly over the luminance range (measured: mean ladder
    158, 125, 103, 85, 69, 49, 25, 8);
    jitter stays within a fraction of the spacing, so the order (and so the luminance
    ladder) is preserved. Colour temperature moves from daylight to a warm lamp as the
    light falls, as in a room going from day to evening.
    """
    k = cfg.levels
    hi, lo = rng.uniform(*cfg.intensity_max), rng.uniform(*cfg.intensity_min)
    p = cfg.spacing_exponent
    enc = np.linspace(hi ** (1 / p), lo ** (1 / p), k)
    step = (enc[0] - enc[-1]) / (k - 1)
    enc[1:-1] += rng.uniform(-cfg.intensity_jitter, cfg.intensity_jitter, k - 2) * step
    intensities = enc ** p
    ambient, diffuse = rng.uniform(*cfg.ambient_coeff), rng.uniform(*cfg.diffuse_coeff)
    azimuth = rng.uniform(0, 2 * np.pi)
    elevation = np.deg2rad(rng.uniform(*cfg.elevation_deg))
    t_bright, t_dark = rng.uniform(*cfg.bright_temperature_k), rng.uniform(*cfg.dark_temperature_k)
    settings = []
    for i, s in enumerate(intensities):
        jitter = np.deg2rad(cfg.direction_jitter_deg)
        az = azimuth + rng.uniform(-jitter, jitter)
        el = float(np.clip(elevation + rng.uniform(-jitter, jitter), np.deg2rad(5), np.deg2rad(90)))
        frac = i / (k - 1)
        temp = float(np.exp(np.log(t_bright) * (1 - frac) + np.log(t_dark) * frac))
        settings.append(IlluminationSetting(float(s), float(ambient), float(diffuse), cfg.specular_coeff,
                                            _direction(az, el), temp, cfg.shadows))
    return settings


def render_group(client, camera: OverheadCamera, settings: list[IlluminationSetting]) -> tuple[list[np.ndarray], RenderPass]:
    """Linear scene radiance (H, W, 3) per setting, and the ambient pass (for depth, masks, albedo)."""
    base = camera.render(client, ambient=1.0, diffuse=0.0, specular=0.0,
                         light_direction=np.array([0.0, 0.0, 1.0]), light_colour=np.ones(3), shadow=False)
    radiance = []
    for s in settings:
        colour = temperature_rgb(s.temperature_k)
        direct = camera.render(client, ambient=0.0, diffuse=s.diffuse, specular=s.specular,
                               light_direction=np.array(s.direction), light_colour=colour, shadow=s.shadows)
        radiance.append(s.intensity * (s.ambient * base.rgb * colour + direct.rgb))
    return radiance, base


@dataclass
class SensorReading:
    rgb: np.ndarray  # (H, W, 3) uint8
    gain: float  # analogue gain the auto-exposure chose
    luminance: float  # mean of the grey-level histogram, 0-255


def degrade(radiance: np.ndarray, cfg: SensorConfig, rng: np.random.Generator,
            optics: OpticsConfig | None = None) -> SensorReading:
    """Turn linear scene radiance into the uint8 frame a real camera would record.

    The meter picks a gain that makes up only part of the missing light
    (``auto_gain_strength``) and never more than ``max_gain``, so darker scenes stay
    darker; shot noise (Poisson in electrons) and read noise are amplified by that gain,
    the ADC quantises before the digital white balance, and the black level crushes
    the weakest signal to zero.
    """
    mean = float(radiance.mean())
    gain = float(np.clip((cfg.target_mean / max(mean, 1e-9)) ** cfg.auto_gain_strength, 1.0, cfg.max_gain))
    electrons = rng.poisson(np.clip(radiance, 0.0, None) * cfg.full_well_e).astype(np.float64)
    electrons += rng.normal(0.0, cfg.read_noise_e, radiance.shape)
    levels = 2 ** cfg.adc_bits - 1
    dn = np.round(np.clip(electrons / cfg.full_well_e * gain, 0.0, 1.0) * levels) / levels
    signal = np.clip((dn - cfg.black_level) / (1.0 - cfg.black_level), 0.0, None)
    wb = 1.0 / temperature_rgb(cfg.white_balance_k)
    wb /= wb[1]  # green-referenced, as camera white balance is
    if optics is not None and optics.white_balance_error > 0:  # an auto white balance that misjudges the light
        wb = wb * np.exp(rng.normal(0.0, optics.white_balance_error, 3) * np.array([1.0, 0.0, 1.0]))
    balanced = np.clip(signal * wb, 0.0, 1.0)
    if optics is not None and optics.response == "filmic":
        balanced = filmic(balanced)
    encoded = balanced ** (1.0 / cfg.gamma)
    rgb = np.round(encoded * 255.0).astype(np.uint8)
    return SensorReading(rgb, gain, luminance(rgb))


def record(radiance: np.ndarray, cfg: SimConfig, rng: np.random.Generator) -> SensorReading:
    """The frame the configured camera records of linear ``radiance``: lens, sensor, tone curve, JPEG."""
    o = cfg.optics
    reading = degrade(lens(radiance, o), cfg.sensor, rng, o)
    if o.jpeg_quality:
        rgb = jpeg_round_trip(reading.rgb, o.jpeg_quality)
        reading = SensorReading(rgb, reading.gain, luminance(rgb))
    return reading
