"""GP-UCB suggestions as a pure function of (settings, index, earlier observations).

Resume exactness is by construction rather than by saving RNG state: suggestion ``i`` uses a fresh
``bayes_opt.BayesianOptimization`` seeded from ``(seed, i)``, with every observation of an earlier
batch registered in index order. So a study rebuilt from its journal makes exactly the suggestion the
uninterrupted run made, whatever the crash history; the cost is one GP fit per suggestion (tens of ms),
which also gives the kriging-believer value of the suggestion for the rest of its batch.

Batches: the first ``init_points`` indices are seeded random points; after that, indices are grouped in
batches of ``workers``. Every suggestion of a batch sees only the observations from before the batch,
plus "kriging believer" stand-ins for the batch's earlier suggestions (their posterior mean as a fake
value), so that K concurrent jobs get K different points and the plan does not depend on which job
finishes first.

Noise: a success rate from n trials is a binomial proportion. Each observation carries its own noise
variance (from ``objectives.observation_noise_var``), passed to the GP as a per-point ``alpha``. The GP
normalises targets (``normalize_y``), so alpha is divided by the variance of the targets, which makes
the noise term exact in success-rate units.

Separation: with common random numbers (one training seed and the same starts for every evaluation)
the objective is deterministic at a point, and a second evaluation there repeats the first to the bit.
``acquisition.min_separation`` > 0 keeps every suggestion from index ``acquisition.from_index`` on at
least that far (each parameter scaled to its bounds) from every observation and believed batch point:
bayes_opt's own UCB maximiser is asked first, and only when its point is too close is the maximum
searched again over seeded random candidates outside the excluded balls, then polished with L-BFGS-B
(a polished point that strays into a ball is not taken). The suggestion records the point it moved
from, and its ``acq_gain`` is that of the separated point, so the stopping rule reads "nothing new is
worth sampling" rather than "the best point is worth sampling again".
"""

from __future__ import annotations

import enum
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from bayes_opt import BayesianOptimization, acquisition
from scipy.optimize import minimize
from sklearn.gaussian_process.kernels import ConstantKernel, Matern

from bo_service.config import StudyConfig


class SuggestionSource(enum.StrEnum):
    RANDOM = "random"
    UCB = "ucb"


@dataclass(frozen=True)
class Observation:
    """One registered point: parameters, objective value and its noise variance (objective units²)."""

    params: dict[str, float]
    value: float
    noise_var: float


@dataclass(frozen=True)
class Suggestion:
    index: int
    params: dict[str, float]
    source: SuggestionSource
    acq_max: float | None = None  # max over the domain of mu + kappa * sigma
    acq_gain: float | None = None  # acq_max minus the best posterior mean at an observed point
    suggest_s: float = 0.0
    moved_from: dict[str, float] | None = None  # the unconstrained UCB maximiser, when it was too close

    def to_json(self) -> dict:
        out = {
            "source": self.source.value,
            "acq_max": self.acq_max,
            "acq_gain": self.acq_gain,
            "suggest_s": self.suggest_s,
        }
        if self.moved_from is not None:
            out["moved_from"] = self.moved_from
        return out


def derived_seed(seed: int, *keys: int) -> int:
    """A 32-bit seed for one use of the study seed (suggestion i, analysis, ...)."""
    return int(np.random.SeedSequence([seed, *keys]).generate_state(1)[0])


def batch_start(cfg: StudyConfig, index: int) -> int:
    """First index of the batch that ``index`` belongs to (random points are batches of their own)."""
    if index < cfg.init_points:
        return index
    return cfg.init_points + ((index - cfg.init_points) // cfg.workers) * cfg.workers


def batch_indices(cfg: StudyConfig, start: int) -> list[int]:
    """The indices of the batch starting at ``start``, cut at the budget."""
    if start < cfg.init_points:
        stop = min(start + cfg.workers, cfg.init_points)
    else:
        stop = min(start + cfg.workers, cfg.budget)
    return list(range(start, stop))


def _make_optimizer(cfg: StudyConfig, rng_seed: int) -> BayesianOptimization:
    opt = BayesianOptimization(
        f=None,
        pbounds={k: tuple(v) for k, v in cfg.bounds.items()},
        acquisition_function=acquisition.UpperConfidenceBound(kappa=cfg.kappa),
        random_state=np.random.RandomState(rng_seed),
        verbose=0,
        allow_duplicate_points=True,  # a noisy objective may be worth sampling twice at one point
    )
    return opt


def _register(cfg: StudyConfig, opt: BayesianOptimization, observations: Sequence[Observation]) -> None:
    values = np.array([o.value for o in observations], dtype=float)
    std = float(np.std(values)) if len(values) else 1.0
    scale = std * std if std > 1e-12 else 1.0  # sklearn's normalize_y divides by std (1 when constant)
    alpha = np.array([max(o.noise_var, cfg.gp.noise_var_min) for o in observations]) / scale
    # The amplitude is fitted too: with a fixed one the GP would take every observed spread for signal.
    kernel = ConstantKernel(1.0, (cfg.gp.amplitude_min, cfg.gp.amplitude_max)) * Matern(
        length_scale=cfg.gp.length_scale,
        length_scale_bounds=(cfg.gp.length_scale_min, cfg.gp.length_scale_max),
        nu=cfg.gp.nu,
    )
    opt.set_gp_params(kernel=kernel, alpha=alpha, n_restarts_optimizer=cfg.gp.n_restarts, normalize_y=True)
    for o in observations:
        opt.register(params=dict(o.params), target=float(o.value))


# sklearn clips a round-off negative posterior variance to 0 and says so; that is the one warning we
# silence (the GP fits run inside bayes_opt, which handles their warnings itself).
_NEGATIVE_VARIANCE = "Predicted variances smaller than 0"


def fit_gp(cfg: StudyConfig, observations: Sequence[Observation], rng_seed: int) -> BayesianOptimization:
    """An optimiser with ``observations`` registered and its GP fitted (for prediction)."""
    if not observations:
        raise ValueError("cannot fit a GP to zero observations")
    opt = _make_optimizer(cfg, rng_seed)
    _register(cfg, opt, observations)
    opt.predict(dict(observations[0].params), fit_gp=True)
    return opt


def predict(opt: BayesianOptimization, points: Sequence[dict[str, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and standard deviation (latent function, noise excluded) at ``points``."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_NEGATIVE_VARIANCE, category=UserWarning)
        mean, std = opt.predict(list(points), return_std=True, fit_gp=False)
    return np.asarray(mean, dtype=float), np.asarray(std, dtype=float)


def _as_floats(params: dict) -> dict[str, float]:
    return {k: float(v) for k, v in params.items()}


def _random_point(cfg: StudyConfig, index: int) -> Suggestion:
    opt = _make_optimizer(cfg, derived_seed(cfg.seed, index))
    return Suggestion(index, _as_floats(opt.random_sample(1)[0]), SuggestionSource.RANDOM)


def _unit(cfg: StudyConfig, points: Sequence[dict[str, float]]) -> np.ndarray:
    """Points as rows in the unit box (each parameter scaled to its bounds)."""
    lo = np.array([b[0] for b in cfg.bounds.values()], dtype=float)
    hi = np.array([b[1] for b in cfg.bounds.values()], dtype=float)
    raw = np.array([[float(p[name]) for name in cfg.bounds] for p in points], dtype=float)
    return (raw - lo) / (hi - lo)


def _from_unit(cfg: StudyConfig, u: np.ndarray) -> dict[str, float]:
    return {
        name: float(lo + ui * (hi - lo)) for (name, (lo, hi)), ui in zip(cfg.bounds.items(), u, strict=True)
    }


def nearest_distance(
    cfg: StudyConfig, point: dict[str, float], observed: Sequence[dict[str, float]]
) -> float:
    """Distance (unit box) from ``point`` to the nearest of ``observed`` (inf when there is none)."""
    if not observed:
        return float("inf")
    return float(np.min(np.linalg.norm(_unit(cfg, observed) - _unit(cfg, [point])[0], axis=1)))


def _separated_maximum(
    cfg: StudyConfig, opt: BayesianOptimization, index: int, observed: Sequence[dict[str, float]]
) -> dict[str, float]:
    """The UCB maximum outside balls of radius ``min_separation`` around ``observed`` (seeded search)."""
    sep = cfg.acquisition.min_separation
    centres = _unit(cfg, observed)
    rng = np.random.default_rng(derived_seed(cfg.seed, index, 1))
    cand = rng.random((cfg.acquisition.candidates, len(cfg.bounds)))
    dist = np.min(np.linalg.norm(cand[:, None, :] - centres[None, :, :], axis=2), axis=1)
    cand = cand[dist >= sep]
    if len(cand) == 0:
        raise ValueError(
            f"suggestion {index}: none of {cfg.acquisition.candidates} candidates lies "
            f"{sep} from the {len(observed)} observed points (acquisition.min_separation too large)"
        )

    def ucb(u: np.ndarray) -> np.ndarray:
        mean, std = predict(opt, [_from_unit(cfg, row) for row in np.atleast_2d(u)])
        return mean + cfg.kappa * std

    values = ucb(cand)
    best_u, best_v = cand[int(np.argmax(values))], float(np.max(values))
    for start in cand[np.argsort(-values)[:5]]:
        res = minimize(
            lambda u: -float(ucb(u)[0]), start, method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(start)
        )
        u = np.clip(res.x, 0.0, 1.0)
        if np.min(np.linalg.norm(centres - u, axis=1)) >= sep and -float(res.fun) > best_v:
            best_u, best_v = u, -float(res.fun)
    return _from_unit(cfg, best_u)


def _ucb_point(cfg: StudyConfig, index: int, observations: Sequence[Observation]) -> tuple[Suggestion, float]:
    """The UCB suggestion at ``index`` and the posterior mean there (one GP fit, inside ``suggest``)."""
    t0 = time.perf_counter()
    opt = _make_optimizer(cfg, derived_seed(cfg.seed, index))
    _register(cfg, opt, observations)
    params = _as_floats(opt.suggest())
    moved_from = None
    observed = [o.params for o in observations]
    sep = cfg.acquisition.min_separation
    if sep > 0 and index >= cfg.acquisition.from_index and nearest_distance(cfg, params, observed) < sep:
        moved_from, params = params, _separated_maximum(cfg, opt, index, observed)
    mean_obs, _ = predict(opt, observed)
    mean_x, std_x = predict(opt, [params])
    acq_max = float(mean_x[0] + cfg.kappa * std_x[0])
    suggestion = Suggestion(
        index,
        params,
        SuggestionSource.UCB,
        acq_max=acq_max,
        acq_gain=acq_max - float(np.max(mean_obs)),
        suggest_s=time.perf_counter() - t0,
        moved_from=moved_from,
    )
    return suggestion, float(mean_x[0])


def plan_batch(cfg: StudyConfig, start: int, observations: Sequence[Observation]) -> list[Suggestion]:
    """The suggestions for the batch starting at ``start``, given every observation before it.

    ``observations`` must be exactly those with index < ``start``, in index order.
    """
    indices = batch_indices(cfg, start)
    if start < cfg.init_points:
        return [_random_point(cfg, i) for i in indices]
    if not observations:
        raise ValueError(f"batch {start}: GP-UCB needs the earlier observations, got none")
    plan: list[Suggestion] = []
    believed = list(observations)
    typical_var = float(np.mean([o.noise_var for o in observations]))
    for i in indices:
        s, mean = _ucb_point(cfg, i, believed)
        plan.append(s)
        believed.append(Observation(s.params, mean, typical_var))  # kriging believer for the next
    return plan
