"""Learned refinement of the weakly observed parameters (z, roll, pitch) from return energy.

A 2-D scanning radar does not measure a target's height, but its narrow elevation beam
makes the energy returned by a reflector depend on where the reflector sits in elevation
(after Jiang et al. 2023). :class:`EnergyModel` is a small MLP regressing the energy (dB)
around a target from its elevation (deg) and range (m) in the radar frame; it is fitted on
recordings whose extrinsic is known (:func:`fit_energy_model`). :func:`refine_extrinsic`
then finds ``z, roll, pitch`` (``x, y, yaw`` held) whose predicted energies best explain the
measured ones, up to one free energy offset (the radar's absolute gain need not match the
training rig's), with a Gaussian prior around the starting point.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ross.calib.solve import Pairs
from ross.errors import RossDataError
from ross.fileio import write_text
from ross.geometry import from_xyz_rpy, to_xyz_rpy, transform_points

def target_features(T_radar_lidar: np.ndarray, lidar_xyz: np.ndarray) -> np.ndarray:
    """``(N, 2)`` elevation (deg) and range (m) of LIDAR centres ``(N, 3)`` in the radar frame."""
    p = transform_points(T_radar_lidar, lidar_xyz)
    r = np.linalg.norm(p, axis=1)
    return np.column_stack([np.degrees(np.arcsin(p[:, 2] / r)), r])


@dataclass
class EnergyModel:
    """MLP ``features (N, 2) -> energy dB (N,)`` (tanh hidden layers); inputs and output standardised."""

    weights: list[np.ndarray]
    biases: list[np.ndarray]
    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: float
    y_std: float
    noise_db: float
    about: str = ""  # what it was fitted on (provenance, saved with it)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        h = (np.asarray(x, float) - self.x_mean) / self.x_std
        for k, (W, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ W + b
            if k < len(self.weights) - 1:
                h = np.tanh(h)
        return h[:, 0] * self.y_std + self.y_mean

    def save(self, path: str | Path) -> None:
        doc = {"format": "ross-energy-mlp", "inputs": ["elevation_deg", "range_m"],
               "weights": [w.tolist() for w in self.weights], "biases": [b.tolist() for b in self.biases],
               "x_mean": self.x_mean.tolist(), "x_std": self.x_std.tolist(), "y_mean": self.y_mean,
               "y_std": self.y_std, "noise_db": self.noise_db, "about": self.about}
        write_text(path, json.dumps(doc))

    @classmethod
    def load(cls, path: str | Path) -> "EnergyModel":
        path = Path(path)
        try:
            d = json.loads(path.read_text())
            if d.get("format") != "ross-energy-mlp":
                raise ValueError("format is not ross-energy-mlp")
            return cls([np.array(w) for w in d["weights"]], [np.array(b) for b in d["biases"]],
                       np.array(d["x_mean"]), np.array(d["x_std"]), float(d["y_mean"]), float(d["y_std"]),
                       float(d["noise_db"]), str(d.get("about", "")))
        except FileNotFoundError:
            raise RossDataError(f"{path}: energy model not found") from None
        except (ValueError, KeyError, TypeError) as e:
            raise RossDataError(f"{path}: not a ross energy model ({e})") from None


def _fit_mlp(x: np.ndarray, y: np.ndarray, hidden: tuple[int, ...], steps: int, lr: float, weight_decay: float,
             seed: int) -> EnergyModel:
    import torch

    torch.manual_seed(seed)
    xm, xs = x.mean(axis=0), x.std(axis=0) + 1e-9
    ym, ys = float(y.mean()), float(y.std() + 1e-9)
    X = torch.tensor((x - xm) / xs, dtype=torch.float64)
    Y = torch.tensor((y - ym) / ys, dtype=torch.float64)
    sizes = [x.shape[1], *hidden, 1]
    layers: list[torch.nn.Module] = []
    for k in range(len(sizes) - 1):
        layers.append(torch.nn.Linear(sizes[k], sizes[k + 1]).double())
        if k < len(sizes) - 2:
            layers.append(torch.nn.Tanh())
    net = torch.nn.Sequential(*layers)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
    for _ in range(steps):
        opt.zero_grad()
        loss = torch.mean((net(X)[:, 0] - Y) ** 2)
        loss.backward()
        opt.step()
    lin = [m for m in net if isinstance(m, torch.nn.Linear)]
    return EnergyModel([m.weight.detach().numpy().T.copy() for m in lin], [m.bias.detach().numpy().copy() for m in lin],
                       xm, xs, ym, ys, 0.0)


def fit_energy_model(features: np.ndarray, energy_db: np.ndarray, *, hidden: tuple[int, ...] = (16,),
                     steps: int = 500, lr: float = 0.01, weight_decay: float = 1e-2, folds: int = 5,
                     seed: int = 0) -> EnergyModel:
    """Fit the MLP to ``features (N, 2)`` → ``energy_db (N,)`` (full-batch AdamW, torch on the CPU).

    The defaults (one hidden layer of 16, weight decay 1e-2, 500 steps) predicted held-out
    calibration sessions best on the twin, leave-one-session-out over 12 sessions: median absolute
    error 1.1 dB (RMS 4.5) against 1.3 dB (RMS 7.3) for 16x16 / 3000 steps, which fits its own
    training targets to 0.5 dB.

    ``noise_db`` is the robust scale (1.4826 × median absolute error) of its ``folds``-fold
    cross-validated errors — what it misses on targets it did not see, not its training residual;
    the errors are heavy-tailed (a few targets off by 10+ dB), hence robust — floored at 0.3 dB."""
    x = np.asarray(features, float)
    y = np.asarray(energy_db, float)
    model = _fit_mlp(x, y, hidden, steps, lr, weight_decay, seed)
    fold = np.random.default_rng(seed).permutation(len(y)) % max(int(folds), 2)
    err = np.empty_like(y)
    for k in range(max(int(folds), 2)):
        held = fold == k
        if held.all() or not held.any():
            err[held] = 0.0
            continue
        m = _fit_mlp(x[~held], y[~held], hidden, steps, lr, weight_decay, seed)
        err[held] = m(x[held]) - y[held]
    model.noise_db = max(1.4826 * float(np.median(np.abs(err))), 0.3)
    return model


#: energy models shipped with ROSS, by name (``energy_model=<name>`` in conf/calib.yaml)
SHIPPED_DIR = Path(__file__).with_name("energy_models")


def load_energy_model(spec: Any) -> EnergyModel | None:
    """The energy model ``spec``: a shipped model's name (:data:`SHIPPED_DIR`, e.g.
    ``navtech_cir_dev``), a JSON path (``benchmarks/bench_calib.py --save-model``), or None /
    ``null`` (refinement off)."""
    if spec is None or str(spec).lower() in ("null", "none", "false", "off"):
        return None
    shipped = SHIPPED_DIR / f"{spec}.json"
    if "/" not in str(spec) and not str(spec).endswith(".json"):
        if not shipped.is_file():
            names = sorted(p.stem for p in SHIPPED_DIR.glob("*.json"))
            raise RossDataError(f"energy_model={spec}: no shipped energy model of that name (have: "
                                f"{', '.join(names)}); or give a JSON path")
        return EnergyModel.load(shipped)
    return EnergyModel.load(spec)


#: the energy residuals' soft-L1 scale (in units of the model's error): quadratic within it, linear beyond
ENERGY_SCALE = 2.0


def _soft_l1(r: np.ndarray, scale: float) -> np.ndarray:
    """Residuals whose squares are the soft-L1 loss of ``r`` (``2 s² (sqrt(1 + (r/s)²) - 1)``), so that
    a plain least-squares solve is robust in these terms while other terms (the priors) stay
    quadratic; ~``r`` for ``|r| << scale``, ~``sqrt(2 s |r|)`` far beyond it."""
    return np.sign(r) * scale * np.sqrt(2.0 * (np.sqrt(1.0 + (r / scale) ** 2) - 1.0))


def refine_extrinsic(pairs: Pairs, T_start: np.ndarray, model: EnergyModel, cfg: Any,
                     T_prior: np.ndarray | None = None) -> np.ndarray:
    """``T_start`` with ``z, roll, pitch`` fitted to the measured energies (``x, y, yaw`` held).

    Minimises ``Σ ρ((E_i - f(e_i, r_i) - b) / σ) + prior`` over ``(z, roll, pitch, b)``: ``σ`` the
    model's cross-validated error, ``ρ`` soft-L1 (the priors stay quadratic: Gaussian, so a few
    targets whose energies the model misses cannot pull the mount many tolerances away), ``b`` the
    radar's gain offset against the training rigs (prior ``cfg.prior_gain_db``), and Gaussian priors around ``T_prior`` (default
    ``T_start``: the nominal mount) of the rig's mounting tolerance ``cfg.prior_z_m`` /
    ``cfg.prior_deg``. Several starts within the tolerance; the lowest cost wins."""
    v0 = to_xyz_rpy(T_start)
    vp = to_xyz_rpy(T_start if T_prior is None else T_prior)
    sig = max(model.noise_db, 0.3)
    pz, pa, pb = float(cfg.prior_z_m), np.radians(float(cfg.prior_deg)), float(cfg.prior_gain_db)

    def full(q: np.ndarray) -> np.ndarray:
        v = v0.copy()
        v[[2, 3, 4]] = q[:3]
        return v

    def f(q: np.ndarray) -> np.ndarray:
        v = full(q)
        pred = model(target_features(from_xyz_rpy(*v), pairs.lidar_xyz))
        prior = np.array([(v[2] - vp[2]) / pz, (v[3] - vp[3]) / pa, (v[4] - vp[4]) / pa, q[3] / pb])
        return np.concatenate([_soft_l1((pairs.energy_db - pred - q[3]) / sig, ENERGY_SCALE), prior])

    q0 = np.r_[v0[[2, 3, 4]], 0.0]
    starts = [q0] + [q0 + np.r_[dz * pz, s * pa, t * pa, 0.0] for dz in (-1, 1) for s in (-1, 1) for t in (-1, 1)]
    best = None
    for start in starts:
        r = least_squares(f, start, x_scale=[0.02, 0.005, 0.005, 1.0])
        if best is None or r.cost < best.cost:
            best = r
    return from_xyz_rpy(*full(best.x))
