"""A drive-by dataset from Python: the paper's car crossing the paper's beam, one road of
ISO 8608 class A, at four speeds and nine bridge temperatures (modulus factors 0.8–1.2),
its body's heave sampled at 1 kHz. One feature of each crossing, the car's mean sag on its
wheels' road while on the bridge (a stiffer bridge sags less under it), fed to a
least-squares model with a scikit-learn-style fit / predict / score: trained on three
speeds, it estimates the modulus factor at the fourth."""
import tempfile
from pathlib import Path

import numpy as np
import polars as pl

import vbisweep

root = Path(__file__).resolve().parents[2]


class PolynomialModel:
    """Least squares on 1, x, x² of one feature, in the fit / predict / score form."""

    def _design(self, x):
        return np.column_stack([np.ones(len(x)), x, x * x])

    def fit(self, x, y):
        self.coef_, *_ = np.linalg.lstsq(self._design(x), y, rcond=None)
        return self

    def predict(self, x):
        return self._design(x) @ self.coef_

    def score(self, x, y):
        residual = y - self.predict(x)
        return 1.0 - residual @ residual / ((y - y.mean()) @ (y - y.mean()))


sweep = vbisweep.Sweep.from_dict(
    {
        "name": "drive-by",
        "structure": {"model_file": "paper-structure.toml"},
        "car": {"model": "rigid_car", "mass": 4.335, "pitch_inertia": 0.012045,
                "axle_spacing": 0.126, "contact_stiffness": 1e5},
        "motion": {"end": "rear_leaves"},
        "solver": {"method": "iterative", "dt": 5e-4, "tolerance": 1e-8},
        "track": {"roughness": "ISO-A", "irregularity_seed": 7},
        "sweep": {"speed": [1.5, 2.0, 2.5, 3.0], "modulus_factor": {"from": 0.8, "to": 1.2, "steps": 9}},
    },
    base=root / "sweeps",
)
with tempfile.TemporaryDirectory() as out:
    result = sweep.run(backend="cpu", out=out, progress=False,
                       histories=["car_heave", "profile_1"], sample_rate=1000.0)
    samples = pl.read_parquet(Path(out) / "histories" / "*.parquet")
    scenarios = result.table.height  # read while the folder is there
crossings = (
    samples.group_by("id", maintain_order=True)
    .agg(pl.col("speed").first(), pl.col("modulus_factor").first(),
         (pl.col("car_heave") - pl.col("profile_1")).mean().alias("sag"))
    .sort("id")
)
x, y = crossings["sag"].to_numpy(), crossings["modulus_factor"].to_numpy()
test = crossings["speed"].to_numpy() == 2.0
model = PolynomialModel().fit(x[~test], y[~test])
error = np.abs(model.predict(x[test]) - y[test]).max()
print(crossings.head())
print(f"{len(y)} crossings; the modulus factor from the car's sag: R² {model.score(x[~test], y[~test]):.4f} "
      f"on the training speeds, {model.score(x[test], y[test]):.4f} at 2 m/s (largest error {error:.4f})")
assert scenarios == len(y) == 36
