"""A trained PINE: network + feature spec + training-split normalization + the ship it was trained for."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from pine.model.features import FeatureSpec, Normalization
from pine.model.network import ForceExport, build_network
from pine.model.uncertainty import VarianceHead
from pine.model.window import KIND as WINDOW
from pine.model.window import WindowSpec, build_window_network, is_window, residual_index
from pine.schema import FORCES, STD

FORMAT = "pine-model/1"


def network_for(spec, net_cfg: Mapping) -> torch.nn.Module:
    """The network of ``net_cfg`` for the input representation ``spec`` (pointwise MLP or a window network)."""
    if is_window(spec):
        return build_window_network(spec, net_cfg)
    return build_network(
        len(spec.names), **{k: net_cfg[k] for k in ("hidden_layers", "width", "activation", "skip")}
    )


def spec_from_dict(d: Mapping):
    """FeatureSpec or WindowSpec from model.json's ``features``."""
    return WindowSpec.from_dict(d) if d.get("kind") == WINDOW else FeatureSpec(**d)


class PineModel:
    """Inference object. ``predict(table)`` -> {"X","Y","N"}: arrays (n,) [N, N, N m], plus "X_std", "Y_std",
    "N_std" when the model has an uncertainty head. A window model's row j estimates the force at t_j from the
    data up to t_j + lag (NaN in the last rows, whose future has not arrived)."""

    def __init__(
        self,
        spec: FeatureSpec,
        norm: Normalization,
        net_cfg: Mapping,
        ship: Mapping,
        net: torch.nn.Module | None = None,
        info: Mapping | None = None,
    ):
        self.spec = spec
        self.norm = norm
        self.net_cfg = (
            {k: net_cfg[k] for k in ("hidden_layers", "width", "activation")}
            | {"skip": bool(net_cfg.get("skip", False))}
            | ({"arch": str(net_cfg.get("arch", "mlp"))} if is_window(spec) else {})
        )
        self.ship = {k: float(ship[k]) for k in ("m", "I_zz", "x_G", "L", "d", "rho")} | {
            "name": str(ship.get("name", ""))
        }
        self.net = net if net is not None else network_for(spec, self.net_cfg)
        self.info = dict(info or {})
        self.uncertainty: VarianceHead | None = None

    @property
    def lag_s(self) -> float | None:
        """The window model's lag [s] (0 = causal); None for a pointwise model."""
        return float(self.spec.lag_s) if is_window(self.spec) else None

    @property
    def feature_columns(self) -> list[str]:
        """Dataset columns this model needs."""
        return self.spec.columns

    @property
    def feature_names(self) -> list[str]:
        """Names of the k feature columns that ``features`` returns."""
        return self.spec.names

    def features(self, table: pd.DataFrame, source: str = "<table>") -> np.ndarray:
        """Raw (unnormalized) features, float32 (n, k)."""
        return self.spec.features(table, source).astype(np.float32)

    def features_and_valid(
        self, table: pd.DataFrame, source: str = "<table>"
    ) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`features`, valid (n,) bool) of ``table``, a window model's in-model EKF run once for both:
        valid are the rows whose estimate reads no state of the filter's warm-up
        (:meth:`pine.model.window.WindowSpec.warm_rows`); every row of a model without that filter."""
        if is_window(self.spec):
            feats, warm = self.spec.features_and_warm(table, source)
            return feats.astype(np.float32), warm
        return self.features(table, source), np.ones(len(table), bool)

    def export_module(self) -> torch.nn.Module:
        """nn.Module: features (n, k) float32 -> SI forces (n, 3), normalization baked in (for ONNX)."""
        # the speed is read from the features only by the prime system (a window model's outputs are standard)
        index = self.spec.speed_index() if self.norm.outputs == "prime" else ("U", (0,))
        mod = ForceExport(self.net, self.norm, self.ship, index, residual_index(self.spec))
        return mod.eval()

    def forces(self, feats: np.ndarray) -> np.ndarray:
        """(n, 3) SI forces of raw features (n, k); rows with a NaN feature give NaN."""
        feats = np.asarray(feats, dtype=np.float32)
        ok = np.isfinite(feats).all(axis=1)
        F = np.full((len(feats), 3), np.nan)
        if ok.any():
            with torch.no_grad():
                F[ok] = (
                    self.export_module()(torch.from_numpy(np.ascontiguousarray(feats[ok]))).double().numpy()
                )
        return F

    def std(self, feats: np.ndarray) -> np.ndarray | None:
        """(n, 3) standard deviation [N, N, N m] of the estimates of raw features (n, k); None without a head."""
        if self.uncertainty is None:
            return None
        return self.uncertainty.std(self.head_state(feats))

    def predict(self, table: pd.DataFrame, source: str = "<table>") -> dict[str, np.ndarray]:
        feats = self.features(table, source)
        F = self.forces(feats)
        out = {f: F[:, i] for i, f in enumerate(FORCES)}
        S = self.std(feats)
        if S is not None:
            out.update({f + STD: S[:, i] for i, f in enumerate(FORCES)})
        return out

    def head_state(self, feats: np.ndarray) -> np.ndarray:
        """(n, c) what the variance head reads of raw features (n, k): a window model's newest sample of each
        channel (its in-model filter's state at t), a pointwise model's features."""
        feats = np.asarray(feats, dtype=float)
        return feats[:, :: self.spec.n_points] if is_window(self.spec) else feats

    def fit_uncertainty(self, features: np.ndarray, residual: np.ndarray, label_std: np.ndarray) -> None:
        """Fit the variance head (pine.model.uncertainty) on held-out raw ``features`` (n, k) and the residuals
        (n, 3) SI of estimates made without them against the pseudo-labels (``pine.model.fit``)."""
        self.uncertainty = VarianceHead.fit(self.head_state(features), residual, label_std)

    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "features": self.spec.to_dict(),
            "feature_names": self.spec.names,
            "feature_columns": self.feature_columns,
            "normalization": self.norm.to_dict(),
            "network": self.net_cfg,
            "ship": self.ship,
            "info": self.info,
            "uncertainty": self.uncertainty.to_dict() if self.uncertainty is not None else None,
        }

    def save(self, directory: str | Path) -> Path:
        """Write ``model.json`` (spec, stats, network config, ship) and ``weights.pt`` (state dict)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "model.json").write_text(json.dumps(self.to_dict(), indent=2, default=float))
        torch.save(self.net.state_dict(), directory / "weights.pt")
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> PineModel:
        directory = Path(directory)
        meta_path = directory / "model.json"
        if not meta_path.exists():
            raise FileNotFoundError(f"{directory}: not a saved PINE model (no model.json)")
        meta = json.loads(meta_path.read_text())
        if meta.get("format") != FORMAT:
            raise ValueError(f"{meta_path}: format {meta.get('format')!r}, expected {FORMAT!r}")
        model = cls(
            spec_from_dict(meta["features"]),
            Normalization.from_dict(meta["normalization"]),
            meta["network"],
            meta["ship"],
            info=meta.get("info"),
        )
        model.net.load_state_dict(torch.load(directory / "weights.pt", weights_only=True))
        model.net.eval()
        model.uncertainty = VarianceHead.from_dict(meta.get("uncertainty"))
        return model
