"""The sweep configuration: what to run, as frozen dataclasses read from TOML or built from flags.

A sweep is the cartesian product of its *grid* axes, run ``repeats`` times per cell, for every
planner listed. ``n_objects`` (the size of the random subset of the objects set each run draws)
is a sweep-level key or a grid axis; every other grid axis is a parameter of the planners.

TOML layout (every table but ``[sweep]`` is optional)::

    [sweep]
    name = "fig3"            # names the results file and the plots
    objects = "demo"         # an objects folder (relative to this file) or "demo"
    repeats = 10             # runs per cell and planner
    base_seed = 0            # every run's subset and seed derive from it (see seeding.py)
    n_objects = 10           # objects drawn per run, unless n_objects is a grid axis

    [[planners]]             # one table per planner; or planners = ["greedy", ...]
    name = "greedy"          # a registered planner name
    label = "greedy"         # how tables and plots name it (default: the name)
    parameters = {}          # that planner's fixed parameters

    [grid]                   # axis = [values]; the cells are their cartesian product
    n_samples = [5, 10, 20, 30]

    [simulation]             # fields of stackplan.physics.SimParams
    [verify]                 # fields of stackplan.physics.build.BuildParams

Every problem raises :class:`~stackplan.errors.ConfigError` with one line naming the file and
the key, for example ``fig3.toml: grid.n_samples[2]: expected an int, float, string or bool``.
"""

from __future__ import annotations

import dataclasses
import itertools
import tomllib
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from stackplan.errors import ConfigError, ParameterError
from stackplan.physics.world import SimParams
from stackplan.planning.registry import DEFAULT_PLANNER

#: ``objects = "demo"`` selects the built-in demo stones (preprocessed on first use, cached).
DEMO_OBJECTS = "demo"

#: The grid axis (or sweep key) that sets how many objects each run draws.
N_OBJECTS = "n_objects"

Scalar = int | float | str | bool

_TABLES = ("sweep", "planners", "grid", "simulation", "verify")
_SWEEP_KEYS = ("name", "objects", "repeats", "base_seed", N_OBJECTS)
_PLANNER_KEYS = ("name", "label", "parameters")


@dataclass(frozen=True)
class PlannerEntry:
    """One planner of a sweep.

    Attributes
    ----------
    name : str
        The registered planner name (:func:`stackplan.planning.registry.make_planner`).
    label : str
        Unique within the sweep; names the planner in results, tables and plots, so the same
        planner can appear twice with different fixed parameters.
    parameters : dict
        Fixed planner parameters; a cell's grid values are added to them per run.
    """

    name: str
    label: str
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SweepConfig:
    """A whole sweep. Build it with :func:`load_config`, :func:`parse_config` or directly.

    Attributes
    ----------
    name : str
        Names the default results file and the plots.
    objects : str
        Path of an objects folder, or :data:`DEMO_OBJECTS`.
    planners : tuple of PlannerEntry
        Every planner runs on the same cells, subsets and seeds.
    grid : tuple of (str, tuple of scalars)
        Ordered axes; the cells are their cartesian product.
    n_objects : int or None
        Objects drawn per run when ``n_objects`` is not a grid axis; None draws the whole set.
    repeats : int
        Runs per cell and planner.
    base_seed : int
        Every run's subset and seeds derive from it, its cell and its repeat index.
    simulation : SimParams
        Physics parameters of every run.
    verify : dict
        Fields of :class:`stackplan.physics.build.BuildParams` (checked by :meth:`verify_params`).
    source : str
        Where the configuration came from (a file path or ``"flags"``), for messages.
    """

    name: str
    objects: str
    planners: tuple[PlannerEntry, ...] = (PlannerEntry(DEFAULT_PLANNER, DEFAULT_PLANNER),)
    grid: tuple[tuple[str, tuple[Scalar, ...]], ...] = ()
    n_objects: int | None = None
    repeats: int = 10
    base_seed: int = 0
    simulation: SimParams = field(default_factory=SimParams)
    verify: Mapping[str, Any] = field(default_factory=dict)
    source: str = "flags"

    def __post_init__(self) -> None:
        where = self.source
        _check_name(self.name, f"{where}: sweep.name")
        if not self.objects:
            raise ConfigError(f"{where}: sweep.objects is required (an objects folder or 'demo')")
        _check_int(self.repeats, f"{where}: sweep.repeats", minimum=1)
        _check_int(self.base_seed, f"{where}: sweep.base_seed", minimum=0)
        if self.n_objects is not None:
            _check_int(self.n_objects, f"{where}: sweep.n_objects", minimum=1)
        if not self.planners:
            raise ConfigError(f"{where}: planners: list at least one planner")
        labels = [p.label for p in self.planners]
        for index, label in enumerate(labels):
            if labels.index(label) != index:
                raise ConfigError(
                    f"{where}: planners[{index}].label: duplicate planner label {label!r}; "
                    "give each entry a distinct label"
                )
        axes = [axis for axis, _ in self.grid]
        for axis, values in self.grid:
            if axes.count(axis) > 1:
                raise ConfigError(f"{where}: grid.{axis}: axis given twice")
            if not values:
                raise ConfigError(f"{where}: grid.{axis}: list at least one value")
            for index, value in enumerate(values):
                if values.index(value) != index:
                    raise ConfigError(f"{where}: grid.{axis}[{index}]: duplicate value {value!r}")
                if axis == N_OBJECTS:
                    _check_int(value, f"{where}: grid.{axis}[{index}]", minimum=1)
        if N_OBJECTS in axes and self.n_objects is not None:
            raise ConfigError(
                f"{where}: sweep.n_objects: n_objects is also a grid axis; set only one of them"
            )
        for index, planner in enumerate(self.planners):
            for axis in axes:
                if axis in planner.parameters:
                    raise ConfigError(
                        f"{where}: planners[{index}].parameters.{axis}: also a grid axis; "
                        "set it in one place"
                    )

    @property
    def axes(self) -> tuple[str, ...]:
        """Names of the grid axes, in order."""
        return tuple(axis for axis, _ in self.grid)

    def cells(self) -> list[dict[str, Scalar | None]]:
        """Every cell of the grid, in grid order; each holds ``n_objects`` (None = all)."""
        names = self.axes
        cells = []
        for values in itertools.product(*(values for _, values in self.grid)):
            cell: dict[str, Scalar | None] = {N_OBJECTS: self.n_objects}
            cell.update(zip(names, values, strict=True))
            cells.append(cell)
        return cells

    def verify_params(self):  # -> stackplan.physics.build.BuildParams
        """The verification parameters, checked (imports :mod:`stackplan.verify` on use)."""
        from stackplan.physics.build import BuildParams

        return _dataclass_from_table(BuildParams, self.verify, f"{self.source}: verify")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (the layout of the TOML file)."""
        return {
            "sweep": {
                "name": self.name,
                "objects": self.objects,
                "repeats": self.repeats,
                "base_seed": self.base_seed,
                N_OBJECTS: self.n_objects,
            },
            "planners": [
                {"name": p.name, "label": p.label, "parameters": dict(p.parameters)}
                for p in self.planners
            ],
            "grid": {axis: list(values) for axis, values in self.grid},
            "simulation": dataclasses.asdict(self.simulation),
            "verify": dict(self.verify),
        }


# ---------------------------------------------------------------------------------------------
# reading


def ready_made_configs() -> tuple[str, ...]:
    """Names of the configurations shipped with stackplan (``fig3``, ``fig4``)."""
    folder = resources.files("stackplan.experiments") / "configs"
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A config file path: an existing file, or the name of a ready-made config."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    if path.exists():
        raise ConfigError(f"{path}: is a folder, expected a TOML sweep configuration")
    packaged = resources.files("stackplan.experiments") / "configs" / f"{name_or_path}.toml"
    if packaged.is_file():
        return Path(str(packaged))
    known = ", ".join(ready_made_configs())
    raise ConfigError(f"{path}: no such config file, nor a ready-made config (ready-made: {known})")


def load_config(name_or_path: str | Path) -> SweepConfig:
    """Read a TOML sweep configuration (a path, or a ready-made name such as ``fig3``)."""
    path = resolve_config_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the config ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML ({exc})") from None
    return parse_config(data, source=str(path), base_dir=path.parent)


def parse_config(
    data: Mapping[str, Any], *, source: str = "config", base_dir: str | Path | None = None
) -> SweepConfig:
    """Build a :class:`SweepConfig` from the TOML layout; relative paths resolve from ``base_dir``.

    Raises
    ------
    ConfigError
        Naming ``source`` and the offending key.
    """
    where = source
    _known_keys(data, _TABLES, where, "")
    sweep = _table(data, "sweep", where, required=True)
    _known_keys(sweep, _SWEEP_KEYS, where, "sweep.")
    name = sweep.get("name", Path(source).stem if source.endswith(".toml") else "")
    if "name" in sweep:
        _check_type(sweep["name"], str, f"{where}: sweep.name", "a string")
    if "objects" not in sweep:
        raise ConfigError(f"{where}: sweep.objects is required (an objects folder or 'demo')")
    objects = sweep["objects"]
    _check_type(objects, str, f"{where}: sweep.objects", "a string")
    if objects != DEMO_OBJECTS and base_dir is not None and not Path(objects).is_absolute():
        objects = str((Path(base_dir) / objects).resolve())
    n_objects = sweep.get(N_OBJECTS)
    if n_objects is not None:
        _check_int(n_objects, f"{where}: sweep.{N_OBJECTS}", minimum=1)

    planners = _parse_planners(data.get("planners", [DEFAULT_PLANNER]), where)
    grid_table = _table(data, "grid", where)
    grid = []
    for axis, values in grid_table.items():
        key = f"{where}: grid.{axis}"
        if not isinstance(values, list):
            values = [values]
        for index, value in enumerate(values):
            if not isinstance(value, int | float | str | bool):
                raise ConfigError(f"{key}[{index}]: expected an int, float, string or bool")
        grid.append((axis, tuple(values)))

    simulation = _dataclass_from_table(
        SimParams, _table(data, "simulation", where), f"{where}: simulation"
    )
    verify = dict(_table(data, "verify", where))
    return SweepConfig(
        name=name,
        objects=objects,
        planners=planners,
        grid=tuple(grid),
        n_objects=n_objects,
        repeats=sweep.get("repeats", 10),
        base_seed=sweep.get("base_seed", 0),
        simulation=simulation,
        verify=verify,
        source=source,
    )


def _parse_planners(value: Any, where: str) -> tuple[PlannerEntry, ...]:
    if not isinstance(value, list):
        raise ConfigError(f"{where}: planners: expected a list of names or [[planners]] tables")
    entries = []
    for index, item in enumerate(value):
        key = f"{where}: planners[{index}]"
        if isinstance(item, str):
            item = {"name": item}
        if not isinstance(item, dict):
            raise ConfigError(f"{key}: expected a planner name or a table")
        _known_keys(item, _PLANNER_KEYS, where, f"planners[{index}].")
        if "name" not in item:
            raise ConfigError(f"{key}.name is required (a registered planner)")
        _check_type(item["name"], str, f"{key}.name", "a string")
        label = item.get("label", item["name"])
        _check_type(label, str, f"{key}.label", "a string")
        _check_name(label, f"{key}.label")
        parameters = item.get("parameters", {})
        if not isinstance(parameters, dict):
            raise ConfigError(f"{key}.parameters: expected a table of planner parameters")
        entries.append(PlannerEntry(item["name"], label, dict(parameters)))
    return tuple(entries)


# ---------------------------------------------------------------------------------------------
# flag overrides


def parse_value(text: str) -> Scalar:
    """A flag value as TOML reads it (``10`` -> int, ``0.5`` -> float, ``true``); else a string."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignment(text: str, *, flag: str) -> tuple[str, list[Scalar]]:
    """``KEY=V1,V2`` -> ``(KEY, [V1, V2])`` for ``--grid`` and ``--param`` flags."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise ConfigError(f"{flag} {text!r}: expected KEY=VALUE[,VALUE...]")
    return key, [parse_value(v.strip()) for v in values.split(",")]


def with_overrides(
    config: SweepConfig,
    *,
    name: str | None = None,
    objects: str | None = None,
    planners: Sequence[str] | None = None,
    parameters: Mapping[str, Scalar] | None = None,
    grid: Mapping[str, Sequence[Scalar]] | None = None,
    n_objects: int | None = None,
    repeats: int | None = None,
    base_seed: int | None = None,
) -> SweepConfig:
    """A copy of ``config`` with command-line overrides applied (None keeps a value).

    ``planners`` replaces the planner list (``NAME`` or ``LABEL=NAME``); ``parameters`` are set
    on every planner; each ``grid`` axis replaces or adds that axis; ``n_objects`` removes an
    ``n_objects`` grid axis.
    """
    changes: dict[str, Any] = {"source": f"{config.source} (with flags)"}
    if name is not None:
        changes["name"] = name
    if objects is not None:
        changes["objects"] = objects if objects == DEMO_OBJECTS else str(Path(objects).resolve())
    entries = config.planners
    if planners:
        entries = tuple(
            PlannerEntry(spec.partition("=")[2], spec.partition("=")[0])
            if "=" in spec
            else PlannerEntry(spec, spec)
            for spec in planners
        )
    if parameters:
        entries = tuple(
            dataclasses.replace(e, parameters={**e.parameters, **parameters}) for e in entries
        )
    changes["planners"] = entries
    axes = dict(config.grid)
    if grid:
        for axis, values in grid.items():
            axes[axis] = tuple(values)
    if n_objects is not None:
        axes.pop(N_OBJECTS, None)
        changes[N_OBJECTS] = n_objects
    elif N_OBJECTS in axes:
        changes[N_OBJECTS] = None
    changes["grid"] = tuple(axes.items())
    if repeats is not None:
        changes["repeats"] = repeats
    if base_seed is not None:
        changes["base_seed"] = base_seed
    return dataclasses.replace(config, **changes)


# ---------------------------------------------------------------------------------------------
# checks


def _table(data: Mapping[str, Any], key: str, where: str, *, required: bool = False) -> dict:
    if key not in data:
        if required:
            raise ConfigError(f"{where}: missing table [{key}]")
        return {}
    value = data[key]
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: {key}: expected a table [{key}]")
    return value


def _known_keys(table: Mapping[str, Any], known: Sequence[str], where: str, prefix: str) -> None:
    for key in table:
        if key not in known:
            raise ConfigError(f"{where}: {prefix}{key}: unknown key (known: {', '.join(known)})")


def _check_type(value: Any, kind: type, key: str, description: str) -> None:
    if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
        raise ConfigError(f"{key}: expected {description}, got {value!r}")


def _check_int(value: Any, key: str, *, minimum: int) -> None:
    _check_type(value, int, key, "an integer")
    if value < minimum:
        raise ConfigError(f"{key}: must be >= {minimum}, got {value}")


def _check_name(value: str, key: str) -> None:
    if not value or any(c in value for c in "/\\\n") or value.strip() != value:
        raise ConfigError(f"{key}: {value!r} is not a usable name (no slashes, not empty)")


def _dataclass_from_table(cls: type, table: Mapping[str, Any], where: str):
    """``cls(**table)`` with each key and value checked against the dataclass's fields."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    values = {}
    for key, value in table.items():
        if key not in fields:
            raise ConfigError(f"{where}.{key}: unknown key (known: {', '.join(fields)})")
        kind = hints[key]
        origin = typing.get_origin(kind)
        args = typing.get_args(kind)
        if origin is tuple:
            if not isinstance(value, list):
                raise ConfigError(f"{where}.{key}: expected a list, got {value!r}")
            value = tuple(value)
        elif origin is typing.Literal:
            if value not in args:
                choices = ", ".join(repr(a) for a in args)
                raise ConfigError(f"{where}.{key}: expected one of {choices}, got {value!r}")
        else:
            accepted = [a for a in (args or (kind,)) if isinstance(a, type)]
            if float in accepted and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            wrong_bool = isinstance(value, bool) and bool not in accepted
            if accepted and (wrong_bool or not isinstance(value, tuple(accepted))):
                names = " or ".join(a.__name__ for a in accepted if a is not type(None))
                raise ConfigError(f"{where}.{key}: expected {names}, got {value!r}")
        values[key] = value
    try:
        return cls(**values)
    except (ParameterError, ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
