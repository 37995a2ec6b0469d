"""A tqdm display for planner progress events (to stderr); the library itself never prints."""

from __future__ import annotations

import sys
from typing import IO

from tqdm import tqdm

from stackplan.planning.base import ProgressEvent


class TqdmProgress:
    """A progress callback that shows the layer, candidates tried, best cost and placed count.

    One bar per layer, reused: it is reset when a new layer starts. Use as a context manager
    (or call :meth:`close`).
    """

    def __init__(self, *, file: IO[str] | None = None, disable: bool = False) -> None:
        self._file = file or sys.stderr
        self._disable = disable
        self._bar: tqdm | None = None
        self._layer: int | None = None

    def __call__(self, event: ProgressEvent) -> None:
        if self._bar is None:
            self._bar = tqdm(
                total=event.candidates_total,
                unit="candidate",
                file=self._file,
                disable=self._disable,
                dynamic_ncols=True,
            )
        bar = self._bar
        if event.layer != self._layer:
            self._layer = event.layer
            bar.set_description(f"layer {event.layer + 1}", refresh=False)
            bar.reset(total=event.candidates_total)
        best = "-" if event.best_cost is None else f"{event.best_cost:.4g}"
        bar.set_postfix(best_cost=best, placed=event.placed, refresh=False)
        bar.update(event.candidates_tried - bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> TqdmProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
