"""Simulated Navtech CIR-DEV: a spinning FMCW radar scan, azimuth by azimuth.

Each of the ``azimuths`` measurements has its own (jittered) encoder angle and time and
uses the vehicle pose at that time. Along each azimuth, ``sub_rays`` lines spread over the
horizontal beam sample the world at every range bin: the ground (height, material, slope)
and the 2.5-D object raster (bottom/top, class, strength, face normal). Per bin the return
power integrates the two-way elevation pattern (Gaussian main lobe, a cosec² ground-fill
skirt below boresight and a sidelobe floor) over what is visible:

* ground: ``γ_m · sin(ψ)^q_m · G(e_g) · Δe_g`` (material backscatter, grazing angle ψ, the
  elevation span Δe_g of the bin's ground patch);
* hard objects: ``γ_c · strength · face(θ) · ∫G de`` over the object's visible elevation span
  (θ: incidence on the face; specular faces flash, oblique ones fade);
* vegetation (bushes, canopies): volume scattering over the span, and a two-way attenuation
  of everything behind it.

Hard objects and the terrain cast shadows (a running elevation horizon along range).

The receiver is coherent, so the image is made from complex amplitudes, not powers: each
cell's scatterers add up to a circular Gaussian amplitude of the cell's mean power (fully
developed speckle); the amplitudes are convolved with the azimuth beam pattern across
neighbouring azimuths and with the range point-spread of the windowed FFT (``range_psf_bins``)
along range, so speckle stays fully developed (exponential intensity) but is correlated over
the beam and the PSF, as in a real Navtech scan. The receiver noise is complex Gaussian per
azimuth, correlated along range by the same FFT window and independent across azimuths. The
intensity saturates, and the log power maps linearly to 16 bits (``dynamic_db`` over 0..65535,
the noise floor ``floor_offset_db`` above code 0). Powers are relative (the sensor's range
compensation is folded into the model; ``range_exponent`` is what remains of the fall-off).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import erf

from ross.geometry import interpolate_poses
from ross.sensors.navtech import PolarScan, encoder_to_azimuth
from ross.sim.world import World
from ross.taxonomy import NAME_TO_ID

ID = NAME_TO_ID
#: ground backscatter: RELLIS id -> (γ, grazing exponent q, scattering layer height m: grass
#: blades, clods and roughness act as a thin volume above the surface)
GROUND_GAMMA = {"grass": (0.5, 0.6, 0.45), "dirt": (0.4, 0.8, 0.15), "mud": (0.25, 1.0, 0.10),
                "puddle": (0.01, 2.0, 0.0), "asphalt": (0.08, 1.4, 0.03), "concrete": (0.1, 1.4, 0.03)}
#: object backscatter per unit elevation span (relative to grass)
OBJECT_GAMMA = {"vehicle": 16000.0, "building": 11000.0, "barrier": 7000.0, "pole": 8000.0, "fence": 2800.0,
                "object": 4000.0, "tree": 1800.0, "log": 800.0, "rubble": 800.0, "person": 200.0, "bush": 2.0}
VEG_GAMMA = {"bush": 0.25, "tree": 0.4}  # volume scattering (bush; tree canopy)


def _table(entries: dict[str, float], default: float) -> np.ndarray:
    t = np.full(256, default)
    for name, v in entries.items():
        t[ID[name]] = v
    return t


G_GAMMA = _table({k: v[0] for k, v in GROUND_GAMMA.items()}, 0.5)
G_Q = _table({k: v[1] for k, v in GROUND_GAMMA.items()}, 1.0)
G_LAYER = _table({k: v[2] for k, v in GROUND_GAMMA.items()}, 0.05)
O_GAMMA = _table(OBJECT_GAMMA, 5.0)


@dataclass
class RadarModel:
    """CIR-DEV parameters (angles in degrees in the config, radians here; powers in dB)."""

    azimuths: int
    rate_hz: float
    encoder_size: int
    encoder_jitter: float
    time_jitter_us: float
    resolution_m: float
    range_offset_m: float
    bins: int
    beam_az: float
    beam_el: float
    boresight: float
    sidelobe: float
    skirt: float
    sub_rays: int
    range_psf_bins: float
    noise_db: float
    dynamic_db: float
    floor_offset_db: float
    saturation_db: float
    gain_db: float
    veg_atten_per_m: float
    shadow: float
    range_exponent: float

    @classmethod
    def from_cfg(cls, cfg: Any, max_range_m: float) -> "RadarModel":
        res = float(cfg.resolution_m)
        return cls(azimuths=int(cfg.azimuths), rate_hz=float(cfg.rate_hz), encoder_size=int(cfg.encoder_size),
                   encoder_jitter=float(cfg.encoder_jitter_counts), time_jitter_us=float(cfg.time_jitter_us),
                   resolution_m=res, range_offset_m=float(cfg.range_offset_m),
                   bins=int(np.ceil((max_range_m - float(cfg.range_offset_m)) / res)),
                   beam_az=np.radians(float(cfg.beam_az_deg)), beam_el=np.radians(float(cfg.beam_el_deg)),
                   boresight=np.radians(float(cfg.boresight_el_deg)), sidelobe=10 ** (float(cfg.sidelobe_db) / 10),
                   skirt=10 ** (float(cfg.skirt_db) / 10), sub_rays=int(cfg.sub_rays),
                   range_psf_bins=float(cfg.range_psf_bins),
                   noise_db=float(cfg.noise_db), dynamic_db=float(cfg.dynamic_db),
                   floor_offset_db=float(cfg.floor_offset_db), saturation_db=float(cfg.saturation_db),
                   gain_db=float(cfg.gain_db), veg_atten_per_m=float(cfg.veg_atten_per_m), shadow=10 ** (float(cfg.shadow_db) / 10),
                   range_exponent=float(cfg.range_exponent))

    @property
    def period_us(self) -> int:
        return int(round(1e6 / self.rate_hz))

    @property
    def ranges(self) -> np.ndarray:
        return (np.arange(self.bins) + 0.5) * self.resolution_m + self.range_offset_m

    # ---------------------------------------------------------------- elevation pattern
    @property
    def _sigma(self) -> float:
        return self.beam_el / 2.3548

    def gain(self, e: np.ndarray) -> np.ndarray:
        """Two-way elevation pattern (peak 1) at elevation ``e`` (rad, radar frame)."""
        s, x = self._sigma, self.boresight - e
        skirt = self.skirt * np.where(x <= 0, 0.0, np.where(x < self.beam_el, 1.0,
                                                            (np.sin(self.beam_el) / np.sin(np.clip(x, 1e-6, 1.5))) ** 2))
        return np.exp(-0.5 * ((e - self.boresight) / s) ** 2) + skirt + self.sidelobe

    def gain_integral(self, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
        """``∫ gain de`` from ``e1`` to ``e2`` (0 where ``e2 <= e1``)."""
        e2 = np.maximum(e2, e1)
        s, b = self._sigma, self.boresight
        main = s * np.sqrt(np.pi / 2) * (erf((e2 - b) / (np.sqrt(2) * s)) - erf((e1 - b) / (np.sqrt(2) * s)))
        xa, xb = np.clip(b - e2, 0, 1.5), np.clip(b - e1, 0, 1.5)  # depression interval
        th = self.beam_el
        flat = np.clip(np.minimum(xb, th) - xa, 0, None)
        lo = np.maximum(xa, th)
        cosec = np.where(xb > lo, np.sin(th) ** 2 * (1 / np.tan(np.maximum(lo, 1e-6)) - 1 / np.tan(np.maximum(xb, 1e-6))),
                         0.0)
        return main + self.skirt * (flat + cosec) + self.sidelobe * (e2 - e1)

    def to_code(self, power: np.ndarray) -> np.ndarray:
        """Relative linear power -> 16-bit code (log-linear, noise floor at ``floor_offset_db``)."""
        db = 10 * np.log10(np.maximum(power, 1e-30))
        db = np.minimum(db, self.saturation_db)
        lo = self.noise_db - self.floor_offset_db
        return np.clip(np.rint((db - lo) / self.dynamic_db * 65535), 0, 65535).astype(np.uint16)


def scan_timing(model: RadarModel, start_us: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Measured encoder counts (clockwise, jittered) and times (us) of one revolution."""
    A = model.azimuths
    step = model.encoder_size / A
    enc = np.rint(np.arange(A) * step + rng.normal(0, model.encoder_jitter, A))
    enc = np.maximum.accumulate(np.clip(enc, 0, model.encoder_size - 1)).astype(np.int64)
    t = start_us + np.rint(np.arange(A) * model.period_us / A + rng.normal(0, model.time_jitter_us, A)).astype(np.int64)
    return enc, np.maximum.accumulate(t)


def simulate_scan(world: World, model: RadarModel, pose_t_us: np.ndarray, T_world_radar: np.ndarray,
                  start_us: int, rng: np.random.Generator) -> PolarScan:
    """One radar revolution starting at ``start_us``, from the dense radar poses."""
    enc, t_az = scan_timing(model, start_us, rng)
    az = encoder_to_azimuth(enc, model.encoder_size)
    T = interpolate_poses(pose_t_us, T_world_radar, t_az)  # (A, 4, 4)
    mean = backscatter(world, model, T, az) * 10 ** (model.gain_db / 10)
    power = coherent_image(mean, 10 ** (model.noise_db / 10), model, rng)
    return PolarScan(power=model.to_code(power), azimuth_rad=az, azimuth_time_us=t_az,
                     resolution_m=model.resolution_m, range_offset_m=model.range_offset_m, encoder=enc,
                     encoder_size=model.encoder_size, valid=np.ones(len(az), bool))


def _circular_gaussian(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Unit-power complex circular Gaussian samples (``E|z|² = 1``)."""
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2.0)


def _convolve(z: np.ndarray, kernel: np.ndarray, axis: int, circular: bool) -> np.ndarray:
    """``z`` convolved with a centred odd-length ``kernel`` along ``axis`` (circular or zero-padded)."""
    h = len(kernel) // 2
    if circular:
        return sum(w * np.roll(z, j, axis=axis) for j, w in zip(range(-h, h + 1), kernel))
    pad = [(0, 0)] * z.ndim
    pad[axis] = (h, h)
    zp = np.pad(z, pad)
    n = z.shape[axis]
    return sum(w * np.take(zp, np.arange(h - j, h - j + n), axis=axis) for j, w in zip(range(-h, h + 1), kernel))


def amplitude_kernels(model: RadarModel, azimuths: int) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude point-spread kernels across azimuths (the horizontal beam) and along range
    (the windowed FFT), each normalised to unit energy so a uniform scene keeps its mean power.

    A power pattern of std ``σ`` is an amplitude pattern of std ``σ·√2``."""
    sig_az = model.beam_az / 2.3548 / (2 * np.pi / azimuths) * np.sqrt(2.0)
    sig_r = max(model.range_psf_bins, 1e-3) * np.sqrt(2.0)
    out = []
    for sig in (sig_az, sig_r):
        h = max(1, int(np.ceil(3 * sig)))
        k = np.exp(-0.5 * (np.arange(-h, h + 1) / max(sig, 1e-3)) ** 2)
        out.append(k / np.sqrt((k * k).sum()))
    return out[0], out[1]


def coherent_image(mean_power: np.ndarray, noise_power: float, model: RadarModel,
                   rng: np.random.Generator) -> np.ndarray:
    """Measured intensity ``(A, bins)`` of cells with ``mean_power``: fully developed speckle
    convolved (as amplitudes) with the beam and the range PSF, plus range-correlated receiver noise."""
    k_az, k_r = amplitude_kernels(model, mean_power.shape[0])
    z = np.sqrt(mean_power) * _circular_gaussian(rng, mean_power.shape)
    z = _convolve(_convolve(z, k_az, axis=0, circular=True), k_r, axis=1, circular=False)
    noise = _convolve(_circular_gaussian(rng, mean_power.shape), k_r, axis=1, circular=False)
    return np.abs(z + np.sqrt(noise_power) * noise) ** 2


def elevation(r: np.ndarray, dz: np.ndarray, k: np.ndarray, zz: np.ndarray) -> np.ndarray:
    """Elevation (rad, radar frame) of a point ``r`` m out along a horizontal ray and ``dz`` m
    above the radar, for a radar whose up axis has component ``k`` along the ray and ``zz`` up."""
    return np.arcsin(np.clip((r * k + dz * zz) / np.sqrt(r * r + dz * dz), -1, 1))


def _sub_rays(model: RadarModel, T: np.ndarray, az: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``sub_rays`` horizontal rays of each azimuth's slot: their beam weights ``(S,)``
    (summing to 1), world directions ``(A, S, 2)`` (unit, horizontal), and the radar up axis's
    component along each ray ``k (A, S, 1)`` and vertical ``zz (A, 1, 1)`` (for :func:`elevation`)."""
    S = model.sub_rays
    sig_az = model.beam_az / 2.3548
    half_step = np.pi / len(az)  # sub-rays cover this azimuth's own slot; the beam blur comes after
    delta = np.linspace(-half_step, half_step, S) if S > 1 else np.zeros(1)
    w_s = np.exp(-0.5 * (delta / sig_az) ** 2)
    w_s /= w_s.sum()
    ang = az[:, None] + delta[None, :]  # (A, S) radar-frame azimuths
    u = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], -1)
    dw = np.einsum("aij,asj->asi", T[:, :3, :3], u)
    dxy = dw[..., :2] / np.linalg.norm(dw[..., :2], axis=-1, keepdims=True)  # (A, S, 2)
    zr = T[:, :3, 2]
    k = np.einsum("asi,ai->as", dxy, zr[:, :2])[..., None]
    return w_s, dxy, k, zr[:, 2][:, None, None]


def backscatter(world: World, model: RadarModel, T: np.ndarray, az: np.ndarray) -> np.ndarray:
    """Mean relative return power ``(A, bins)`` of each azimuth's own slot and range bin (before
    speckle, beam and range spread) for radar poses ``T (A, 4, 4)`` at azimuths ``az``."""
    w_s, dxy, k, zz = _sub_rays(model, T, az)
    o = T[:, :3, 3]
    r = model.ranges[None, None, :]
    x = o[:, None, None, 0] + dxy[..., 0:1] * r
    y = o[:, None, None, 1] + dxy[..., 1:2] * r
    oz = o[:, None, None, 2]
    ter, ras = world.terrain, world.raster
    g, n = ter.height_normal_at(x, y)
    mat = ter.material_at(x, y)
    inside = ter.inside(x, y)
    e_g = elevation(r, g - oz, k, zz)
    col = ras.columns_at(x, y, g)
    iy, ix, has, bot_c = col.iy, col.ix, col.has, col.bottom
    lab = ras.label[iy, ix]
    veg = has & (ras.canopy[iy, ix] | (lab == ID["bush"]))
    hard = has & ~veg
    e_top = elevation(r, col.top - oz, k, zz)
    e_bot = elevation(r, bot_c - oz, k, zz)
    # shadow horizon: the highest elevation of terrain or hard objects at shorter range
    occl = np.where(hard, np.maximum(e_top, e_g), e_g)
    horizon = np.maximum.accumulate(occl, axis=-1)
    horizon = np.concatenate([np.full(horizon.shape[:-1] + (1,), -np.pi / 2), horizon[..., :-1]], axis=-1)
    # vegetation path length through the main beam -> two-way attenuation behind it
    in_beam = veg & (e_top > model.boresight - model.beam_el) & (e_bot < model.boresight + model.beam_el)
    path = np.cumsum(in_beam, axis=-1) * model.resolution_m
    path = np.concatenate([np.zeros(path.shape[:-1] + (1,)), path[..., :-1]], axis=-1)
    trans = np.exp(-2 * model.veg_atten_per_m * path)
    # ground
    to_radar = np.stack([-dxy[..., 0:1] * r, -dxy[..., 1:2] * r, oz - g], -1)
    to_radar /= np.linalg.norm(to_radar, axis=-1, keepdims=True)
    sin_psi = np.clip(np.sum(n * to_radar, axis=-1), 0.0, 1.0)
    de_g = np.abs(np.gradient(e_g, axis=-1))
    covered = has & (bot_c <= g + 0.1)
    e_layer = elevation(r, g + G_LAYER[mat] - oz, k, zz)
    surface = np.where(e_g > horizon, sin_psi ** G_Q[mat] * model.gain(e_g) * de_g, 0.0)
    layer = model.gain_integral(np.maximum(e_g, horizon), e_layer)
    p_ground = np.where(covered, 0.0, G_GAMMA[mat] * (surface + layer))
    # objects
    span = np.zeros(has.shape)
    hb, ht, hh = e_bot[has], e_top[has], horizon[has]
    lit = model.gain_integral(np.maximum(hb, hh), ht)
    # the shadowed part still gets diffracted / multipath energy, ``shadow_db`` down
    dark = model.gain_integral(hb, np.minimum(ht, np.maximum(hh, hb)))
    span[has] = lit + model.shadow * dark
    na = ras.normal_angle[iy, ix]
    cos_face = np.clip(-(np.cos(na) * dxy[..., 0:1] + np.sin(na) * dxy[..., 1:2]), 0.0, 1.0)
    face = 0.15 + 0.85 * cos_face**4
    strength = ras.strength[iy, ix]
    gamma_hard = O_GAMMA[lab] * strength * face
    gamma_veg = np.where(ras.canopy[iy, ix], VEG_GAMMA["tree"], VEG_GAMMA["bush"]) * strength
    p_obj = np.where(hard, gamma_hard, np.where(veg, gamma_veg, 0.0)) * span
    p = (p_ground + p_obj) * trans * inside * r ** (-model.range_exponent)
    return np.tensordot(p, w_s, axes=([1], [0]))  # (A, bins)
