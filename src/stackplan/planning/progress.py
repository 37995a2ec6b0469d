"""A tqdm display for planner progress events (to stderr); the library itself never prints."""

from __future__ import annotations

import sys
from typing import IO

from tqdm import tqdm

from stackplan.planning.base import ProgressEvent


class TqdmProgress:
    """A progress callback that shows the layer, candidates tried, the best cost (when the
    planner reports one) and the placed count.

    One bar per layer, reused: it is reset when a new layer starts. The bar opens at the first
    event, so an error found before the search starts is printed alone. By default
    (``disable=None``) it draws only when ``file`` is a terminal: never ``\\r`` frames into a
    log file. Use as a context manager (or call :meth:`close`).
    """

    def __init__(self, *, file: IO[str] | None = None, disable: bool | None = None) -> None:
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
                disable=self._disable,  # None: tqdm draws only on a terminal
                dynamic_ncols=True,
            )
        bar = self._bar
        if event.layer != self._layer:
            self._layer = event.layer
            bar.set_description(f"layer {event.layer + 1}", refresh=False)
            bar.reset(total=event.candidates_total)
        postfix: dict[str, str | int] = {}
        if event.best_cost is not None:
            postfix["best_cost"] = f"{event.best_cost:.4g}"
        postfix["placed"] = event.placed
        bar.set_postfix(postfix, refresh=False)
        bar.update(event.candidates_tried - bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> TqdmProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
