"""The confidence region of ``trisplit fit``: a parametric bootstrap over seeds and points.

Every replicate ``b`` reuses the candidates already run (no new simulation):

1. **Data noise.** Pseudo-data ``y_b = F_hat(best) + c (P_s(best) - F_hat(best)) sqrt(N/(N-1))``
   for a seed ``s`` drawn at random: the data is taken to be one specimen of
   the fitted model (the seed-to-seed scatter of the best candidate, with its
   correlation along each curve), scaled by ``c = max(1, rms residual / rms
   seed scatter)`` when the data sit further from the model than one
   specimen does (a real sand is not a trisplit run).
2. **Model noise.** Each candidate's prediction is the mean over ``N - 1``
   seeds drawn with replacement from the seeds other than ``s`` (the same
   draw for every candidate: common random numbers).
3. **Points.** The objective's points are weighted by a multinomial
   resample of the data points.

The replicate's estimate is the candidate of least weighted ``J``; when that
candidate lies within two finest steps of the best one, where the search
has refined, it is replaced by the minimum of a quadratic surrogate of ``J``
fitted (least squares) to the candidates in that box (:func:`surrogate_min`):
the estimates are then not tied to the grid. The point estimate is the same
surrogate minimum on the data. The region is, per parameter, the 2.5-97.5 %
range of the estimates widened by ``widen`` finest steps on each side;
``log2 sigma0`` for ``sigma0``. The bootstrap correlation of ``m`` and ``log2 sigma0`` measures
the ridge along which they trade off.
"""

from __future__ import annotations

import numpy as np

from trisplit.studies.fit_model import objective

__all__ = ["bootstrap", "region", "surrogate_min", "local_box"]


def _features(X: np.ndarray) -> np.ndarray:
    p = X.shape[1]
    cols = [np.ones(len(X))] + [X[:, i] for i in range(p)]
    cols += [X[:, i] * X[:, j] for i in range(p) for j in range(i, p)]
    return np.stack(cols, 1)


def local_box(X: np.ndarray, best: int, step: np.ndarray) -> np.ndarray:
    """Indices of the candidates within two ``step`` of candidate ``best`` in every coordinate."""
    return np.flatnonzero((np.abs(X - X[best]) <= 2 * step + 1e-9).all(axis=1))


def surrogate_min(X: np.ndarray, J: np.ndarray, centre: np.ndarray, step: np.ndarray,
                  n: int = 17) -> np.ndarray | None:
    """Minimum of a quadratic fitted to ``J`` at ``X``, over the box ``centre +- 2 step``.

    ``None`` when there are too few points for the fit. The minimum is taken on
    an ``n``-point grid per coordinate of the box (robust to an indefinite fit).

    Examples
    --------
    >>> X = np.stack(np.meshgrid([-1., 0, 1], [-1., 0, 1]), -1).reshape(-1, 2)
    >>> J = (X[:, 0] - 0.5) ** 2 + (X[:, 1] + 0.25) ** 2
    >>> surrogate_min(X, J, np.zeros(2), np.array([0.5, 0.5]), n=9).tolist()
    [0.5, -0.25]
    """
    F = _features(X)
    if len(X) < F.shape[1] + 2:
        return None
    coef, *_ = np.linalg.lstsq(F, J, rcond=None)
    axes = [np.linspace(c - 2 * s, c + 2 * s, n) for c, s in zip(centre, step)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(centre))
    return G[int(np.argmin(_features(G) @ coef))]


def bootstrap(X: np.ndarray, preds: list[np.ndarray], target: np.ndarray, best: int,
              step: np.ndarray, n_boot: int = 400, seed: int = 0) -> np.ndarray:
    """Bootstrap estimates, ``(n_boot, p)`` coordinates (module docstring).

    Parameters
    ----------
    X : (n_candidates, p) search coordinates
    preds : per candidate, ``(N seeds, n_points)`` predictions (same seeds)
    target : (n_points,) data
    best : index of the best candidate
    step : finest search step per coordinate
    """
    rng = np.random.default_rng(seed)
    P = np.stack(preds)                        # (n_c, N, n_pts)
    n_c, N, n_pts = P.shape
    mean_best = P[best].mean(axis=0)
    if N > 1:
        scatter = (P[best] - mean_best) * np.sqrt(N / (N - 1))
        rms_seed = float(np.sqrt((scatter ** 2).mean()))
    else:
        scatter, rms_seed = np.zeros((1, n_pts)), 0.0
    rms_res = float(np.sqrt(((target - mean_best) ** 2).mean()))
    c = max(1.0, rms_res / rms_seed) if rms_seed > 0 else 1.0
    noise = scatter if rms_seed > 0 else None
    box = local_box(X, best, step)
    out = np.empty((n_boot, X.shape[1]))
    for b in range(n_boot):
        if noise is not None:
            s = int(rng.integers(N))
            y = mean_best + c * noise[s]
            others = np.delete(np.arange(N), s)
            pick = rng.choice(others, size=N - 1, replace=True)
        else:
            y = target + rng.normal(0.0, rms_res, n_pts)
            pick = np.arange(N)
        w = rng.multinomial(n_pts, np.full(n_pts, 1.0 / n_pts)).astype(float)
        means = P[:, pick, :].mean(axis=1)
        J = np.array([objective(means[i], y, w) for i in range(n_c)])
        k = int(np.argmin(J))
        x = surrogate_min(X[box], J[box], X[best], step) if k in box else None
        out[b] = X[k] if x is None else x
    return out


def region(estimates: np.ndarray, best: np.ndarray, step: np.ndarray, names: tuple[str, ...],
           widen: float = 0.5) -> dict:
    """Per-parameter intervals (coordinates) and the ``m``-``sigma0`` correlation.

    ``best`` is a point (or rows of points) each interval must contain: the
    estimate and the best candidate run.
    """
    best = np.atleast_2d(best)
    lo = np.minimum(np.percentile(estimates, 2.5, axis=0), best.min(axis=0)) - widen * step
    hi = np.maximum(np.percentile(estimates, 97.5, axis=0), best.max(axis=0)) + widen * step
    out = {"intervals": {n: (float(a), float(b)) for n, a, b in zip(names, lo, hi)},
           "bootstrap_sd": {n: float(s) for n, s in zip(names, estimates.std(axis=0))}}
    if "m" in names and "sigma0" in names:
        i, j = names.index("m"), names.index("sigma0")
        sd = estimates[:, [i, j]].std(axis=0)
        out["corr_m_log2_sigma0"] = (float(np.corrcoef(estimates[:, i], estimates[:, j])[0, 1])
                                     if (sd > 0).all() else None)
    return out
