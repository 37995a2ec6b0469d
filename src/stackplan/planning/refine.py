"""Local refinement of a good placement: the cross-entropy method over yaw and offset, in physics.

A candidate drawn from a resting pose is a good guess, not an optimum: a few degrees of yaw or a
few millimetres of offset can move its contacts onto a better part of an irregular top. The
cross-entropy method searches that neighbourhood without gradients (physics is not smooth):
sample a population around the current mean, simulate every sample, refit the mean and spread
to the best few (the elites), repeat. Every sample is a full release with the tower dynamic, so
whatever it returns is valid by construction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import numpy as np

from stackplan import paramcheck
from stackplan.errors import ParameterError

Scored = TypeVar("Scored")


@dataclass(frozen=True)
class RefineParams:
    """Cross-entropy refinement of a layer's best placements.

    Attributes
    ----------
    refined : int
        How many of a layer's best standing placements are refined (0 switches it off).
    iterations : int
        Rounds of sampling and refitting.
    population : int
        Samples per round.
    elites : int
        Best samples the distribution is refitted to.
    yaw_deg : float
        Initial standard deviation of the yaw.
    offset_m : float
        Initial standard deviation of the x and y offset of the centre of mass.
    """

    refined: int = field(default=0, metadata={"help": "placements refined per layer (0: off)"})
    iterations: int = field(default=2, metadata={"help": "cross-entropy rounds"})
    population: int = field(default=6, metadata={"help": "samples per round"})
    elites: int = field(default=2, metadata={"help": "samples the distribution is refitted to"})
    yaw_deg: float = field(default=20.0, metadata={"help": "initial yaw standard deviation"})
    offset_m: float = field(default=0.006, metadata={"help": "initial offset standard deviation"})

    def __post_init__(self) -> None:
        paramcheck.integers(self, ("refined",))
        paramcheck.integers(self, ("iterations", "population", "elites"), minimum=1)
        if self.elites > self.population:
            raise ParameterError(
                f"elites ({self.elites}) must not exceed population ({self.population})"
            )
        paramcheck.numbers(self, ("yaw_deg", "offset_m"))
        paramcheck.typed(self)


@dataclass(frozen=True)
class Refined(Generic[Scored]):
    """What :func:`cross_entropy` found.

    Attributes
    ----------
    best : Scored
        The best result seen (the start if nothing beat it).
    best_cost : float
    mean : (3,) float
        Final mean of (yaw, x, y).
    evaluations : int
        Samples simulated.
    improved : bool
        Whether a sample beat the start.
    """

    best: Scored
    best_cost: float
    mean: np.ndarray
    evaluations: int
    improved: bool


def cross_entropy(
    evaluate: Callable[[np.ndarray], tuple[float, Scored] | None],
    start: np.ndarray,
    start_cost: float,
    start_result: Scored,
    *,
    params: RefineParams,
    rng: np.random.Generator,
    discard: Callable[[Scored], None] | None = None,
) -> Refined[Scored]:
    """Minimise ``evaluate`` over (yaw, x, y) near ``start`` with the cross-entropy method.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(x)`` with ``x = (yaw_rad, x_m, y_m)`` returns ``(cost, result)``, or None
        when the sample does not stand.
    start : (3,) float
        The candidate's yaw and target.
    start_cost, start_result
        Its cost and result.
    params : RefineParams
    rng : numpy.random.Generator
    discard : callable, optional
        Called on every result that is not returned (to free its physics state).

    Returns
    -------
    Refined
    """
    mean = np.asarray(start, dtype=float).copy()
    spread = np.array([np.radians(params.yaw_deg), params.offset_m, params.offset_m])
    floor = spread * 0.1
    best_cost, best = float(start_cost), start_result
    evaluations = 0
    for _ in range(params.iterations):
        samples = mean + rng.normal(size=(params.population, 3)) * spread
        scored: list[tuple[float, int, np.ndarray, Scored]] = []
        for index, sample in enumerate(samples):
            evaluations += 1
            outcome = evaluate(sample)
            if outcome is not None:
                scored.append((outcome[0], index, sample, outcome[1]))
        scored.sort(key=lambda item: (item[0], item[1]))
        for cost, _, _, result in scored:
            if cost < best_cost:
                if discard is not None and best is not start_result:
                    discard(best)
                best_cost, best = cost, result
            elif discard is not None:
                discard(result)
        elites = [item[2] for item in scored[: params.elites]]
        if not elites:
            spread = spread * 0.5  # nothing stood: search closer to the mean
            continue
        points = np.array(elites)
        mean = points.mean(axis=0)
        spread = np.maximum(points.std(axis=0) if len(points) > 1 else spread * 0.5, floor)
    return Refined(
        best=best,
        best_cost=best_cost,
        mean=mean,
        evaluations=evaluations,
        improved=best is not start_result,
    )
