"""The RBF expansion f(X) = sum_t c_t exp(-gamma |(X - offset)/scale - s_t|^2) + b (eq. (10)): the paper's
SVR's and the GP's posterior mean's quality model as arrays, with exact values and gradients. numpy only:
planning with a shipped prior (sqgrasp.planning) loads it without importing scikit-learn. Re-exported by
sqgrasp.learn, where it has always been documented."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, real

__all__ = ["RBFExpansion"]



@dataclass(frozen=True, eq=False)
class RBFExpansion:
    """f(X) = sum_t coef[t] exp(-gamma |(X - offset)/scale - centers[t]|^2) + intercept (eq. (10); offset 0 and
    scale 1 unless the features are standardised). centers (n, d), coef (n,), offset and scale (d,)."""

    centers: NDArray[np.float64]
    coef: NDArray[np.float64]
    intercept: float
    gamma: float
    offset: NDArray[np.float64]
    scale: NDArray[np.float64]

    def __post_init__(self) -> None:
        c = finite_array("centers", self.centers, ndim=2)
        n, d = c.shape
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "coef", finite_array("coef", self.coef, shape=(n,)))
        object.__setattr__(self, "intercept", real("intercept", self.intercept))
        object.__setattr__(self, "gamma", real("gamma", self.gamma, low=0.0, low_open=True))
        object.__setattr__(self, "offset", finite_array("offset", self.offset, shape=(d,)))
        s = finite_array("scale", self.scale, shape=(d,))
        if np.any(s <= 0):
            raise ValueError(f"scale must be positive, got {s!r}")
        object.__setattr__(self, "scale", s)

    @staticmethod
    def from_centers(centers: Any, coef: Any, intercept: float = 0.0, gamma: float = 0.1) -> RBFExpansion:
        """An expansion on raw features (offset 0, scale 1)."""
        c = finite_array("centers", centers, ndim=2)
        d = c.shape[1]
        return RBFExpansion(c, coef, intercept, gamma, np.zeros(d), np.ones(d))

    @property
    def n_features(self) -> int:
        """Input dimension d."""
        return self.centers.shape[1]

    @property
    def raw_centers(self) -> NDArray[np.float64]:
        """The centres in the input space: centers * scale + offset."""
        return self.centers * self.scale + self.offset

    def _input(self, X: Any) -> tuple[NDArray[np.float64], bool]:
        x = finite_array("X", X)
        single = x.ndim == 1
        x = np.atleast_2d(x)
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise ValueError(f"X must have shape (N, {self.n_features}) or ({self.n_features},), got {np.shape(X)}")
        return x, single

    def value_and_gradient(self, X: Any, gradient: bool = True) -> tuple[Any, Any]:
        """f(X) (N,) and, with gradient=True, df/dX (N, d) exactly (or a scalar and (d,) for one X)."""
        x, single = self._input(X)
        z = (x - self.offset) / self.scale
        n = len(z)
        value = np.empty(n)
        grad = np.empty((n, self.n_features)) if gradient else None
        block = max(1, int(4_000_000 // max(1, self.centers.size)))
        for lo in range(0, n, block):
            diff = self.centers[None, :, :] - z[lo:lo + block, None, :]  # (b, n_sv, d)
            w = self.coef * np.exp(-self.gamma * np.einsum("bsd,bsd->bs", diff, diff))  # (b, n_sv)
            value[lo:lo + block] = w.sum(axis=1) + self.intercept
            if grad is not None:
                grad[lo:lo + block] = 2.0 * self.gamma * np.einsum("bs,bsd->bd", w, diff) / self.scale
        if single:
            return float(value[0]), (None if grad is None else grad[0])
        return value, grad

    def value(self, X: Any) -> Any:
        """f(X): (N,) for (N, d) input, a float for (d,)."""
        return self.value_and_gradient(X, gradient=False)[0]

    def gradient(self, X: Any) -> Any:
        """df/dX: (N, d) for (N, d) input, (d,) for (d,)."""
        return self.value_and_gradient(X)[1]

    def condition(self, xa: Any, dims: slice = slice(0, 2)) -> RBFExpansion:
        """Fix the input columns `dims` (a leading or trailing contiguous slice) at `xa`: the expansion in the
        other columns, each coefficient reweighted by exp(-gamma |x^a_t - X^a|^2) as in eq. (11)."""
        idx = np.arange(self.n_features)[dims]
        if len(idx) == 0 or len(idx) == self.n_features:
            raise ValueError(f"dims = {dims!r} must select some but not all of the {self.n_features} columns")
        a = finite_array("xa", xa, shape=(len(idx),))
        rest = np.setdiff1d(np.arange(self.n_features), idx)
        za = (a - self.offset[idx]) / self.scale[idx]
        diff = self.centers[:, idx] - za
        coef = self.coef * np.exp(-self.gamma * np.einsum("sd,sd->s", diff, diff))
        return RBFExpansion(self.centers[:, rest], coef, self.intercept, self.gamma, self.offset[rest],
                            self.scale[rest])
