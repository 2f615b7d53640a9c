"""Named environments (``data/environments.toml``, and one's own files named by ``$LMSLAM_ENVIRONMENTS``)
and how each is built, cached per process.

A name is one of the registry's tables (``manhattan``, ``intel-a``, ...), a family member
(``office-<seed>``: procedural building number ``seed``; ``manhattan-<rows>``: a ``rows`` x ``rows``
Manhattan world whose feature count grows with its area), or the path of a ROS map YAML. Real maps are
read from the data folder (:func:`lmslam.paths.data_dir`); they are never part of this repository.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from lmslam import paths
from lmslam.config import check_number, from_dict, in_file, qualified, read_toml, sets
from lmslam.errors import ConfigError, LmslamError, MissingDataError
from lmslam.world.features import FeatureConfig, sample_features
from lmslam.world.occupancy import CleanupConfig
from lmslam.world.places import PlaceConfig, restrict_places
from lmslam.world.types import Environment, OccupancyMap, Place

REGISTRY_FILE = "environments.toml"
_FAMILY = re.compile(r"^(?P<base>[a-z][a-z0-9_]*)-(?P<n>\d+)$")


@dataclass(frozen=True)
class EnvironmentSpec:
    """One table of ``data/environments.toml``.

    ``kind``: ``manhattan`` | ``office`` (procedural; ``generator`` holds the generator's parameters)
    or ``map`` (``map``: a ROS map YAML relative to the data folder, or absolute; ``crop_m``: the part
    ``[x_min, y_min, x_max, y_max]`` in metres of the map's frame; ``resolution``: coarsen to this many
    metres per cell). ``places``: ``classify`` (the general classifier) or ``exact`` (the generator's
    own labels). ``place_classes``: the classes the robot can discern there; the others are merged
    into these (see :func:`lmslam.world.places.restrict_places`). ``label``: the title of pictures and
    tables (default: the name).
    """

    kind: Literal["manhattan", "office", "map"]
    description: str = ""
    label: str = ""
    map: str | None = None
    crop_m: tuple[float, float, float, float] | None = None
    resolution: float | None = None
    places: Literal["classify", "exact"] = "classify"
    place_classes: tuple[str, ...] = ("room", "doorway", "corridor", "junction")
    generator: dict[str, Any] = field(default_factory=dict)
    features: FeatureConfig = FeatureConfig()
    cleanup: CleanupConfig = CleanupConfig()
    classifier: PlaceConfig = PlaceConfig()


def _parse_spec(name: str, table: Any) -> EnvironmentSpec:
    if not isinstance(table, dict):
        raise ConfigError(name, "an environment must be a TOML table")
    spec = from_dict(EnvironmentSpec, table, prefix=name)
    if {"count", "density_per_m2"} <= set(table.get("features", {})):  # the count won, the density was unread
        raise ConfigError(f"{name}.features.density_per_m2", "give count or density_per_m2, not both")
    if spec.kind == "map" and not spec.map:
        raise ConfigError(f"{name}.map", "a 'map' environment needs the path of a ROS map YAML")
    if spec.resolution is not None:  # here, before the map is read; finer than the map's: coarsen_factor
        check_number(f"{name}.resolution", spec.resolution, above=0.0)
    if spec.places == "exact" and spec.kind == "map":
        raise ConfigError(f"{name}.places", "only generated worlds have exact place labels")
    known = {p.name.lower() for p in Place}
    bad = [c for c in spec.place_classes if c not in known]
    if bad or not spec.place_classes:
        raise ConfigError(f"{name}.place_classes", f"unknown class(es) {bad} (known: {sorted(known)})")
    return spec


@functools.lru_cache(maxsize=4)
def _registry(path: str) -> dict[str, EnvironmentSpec]:
    data = read_toml(path)
    try:
        return {name: _parse_spec(name, table) for name, table in data.items()}
    except ConfigError as err:  # the registry is a file of its own, which a user may have edited
        raise in_file(err, path) from None


def _own_registry(path: Path) -> dict[str, EnvironmentSpec]:
    """The tables of one's own registry file, a relative ``map`` made absolute from the file's folder (it
    lives beside one's maps, not in the data folder)."""
    if not path.is_file():
        raise MissingDataError(f"${paths.ENVIRONMENTS_ENV} names {path}, which is not a file")
    folder = path.resolve().parent
    return {name: dataclasses.replace(spec, map=str(folder / spec.map)) if spec.map else spec
            for name, spec in _registry(str(path)).items()}  # fmt: skip


@functools.lru_cache(maxsize=4)
def _merged(shipped: str, own: tuple[Path, ...]) -> tuple[dict[str, EnvironmentSpec], dict[str, str]]:
    """The tables of all registry files, and the file of each."""
    merged, origin = dict(_registry(shipped)), dict.fromkeys(_registry(shipped), shipped)
    for path in own:
        for name, spec in _own_registry(path).items():
            if name in merged:  # runs record environments by name: one name, one environment
                why = f"{origin[name]} has an environment of that name already: give yours another name"
                raise in_file(ConfigError(name, why), path)
            merged[name], origin[name] = spec, str(path)
    return merged, origin


def registry(path: str | Path | None = None) -> dict[str, EnvironmentSpec]:
    """All environment tables of ``data/environments.toml`` and of the files ``$LMSLAM_ENVIRONMENTS`` names
    (or of ``path`` alone), validated."""
    if path is not None:
        return _registry(str(Path(path)))
    return _merged(str(paths.repo_data() / REGISTRY_FILE), paths.own_registries())[0]


def defining_table(name: str) -> tuple[str, str] | None:
    """The registry table that defines environment ``name`` (its family's: ``office`` for office-3) and the
    file that holds it; None for a map YAML."""
    specs, origin = _merged(str(paths.repo_data() / REGISTRY_FILE), paths.own_registries())
    match = _FAMILY.match(name)
    table = name if name in specs else match["base"] if match and match["base"] in specs else None
    return (table, origin[table]) if table is not None else None


def list_environments() -> list[str]:
    """The registry's names, in file order (``office`` stands for ``office-<seed>``, i.e. ``office-0``;
    ``manhattan-<rows>`` resizes the Manhattan world)."""
    return list(registry())


def _is_yaml_path(name: str) -> bool:
    return name.lower().endswith((".yaml", ".yml"))


def _is_image(name: str) -> bool:
    return name.lower().endswith((".pgm", ".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".gif"))


def canonical_name(name: str) -> str:
    """``name``, a map YAML's path made absolute: what a run records, so that it finds the map again when it
    is resumed or evaluated from another folder."""
    return str(Path(name).resolve()) if _is_yaml_path(name) else name


def environment_label(name: str) -> str:
    """How tables, titles and journals name an environment: a map YAML by its file name without extension
    (a full path would crowd them), a registry name as it is."""
    return Path(name).stem if _is_yaml_path(name) else name


def environment_title(name: str) -> str:
    """How a table's heading or a picture's title names an environment: its registry ``label`` (the
    paper's name, "FR079 A"), else `environment_label` (what a command line takes)."""
    spec = registry().get(name)
    return spec.label if spec is not None and spec.label else environment_label(name)


def resolve(name: str) -> tuple[EnvironmentSpec, dict[str, Any]]:
    """The spec of ``name`` and the family parameters its name carries (``{"seed": 3}`` for office-3,
    ``{"rows": 24}`` for manhattan-24). Unknown names raise LmslamError listing the known ones."""
    if _is_yaml_path(name):
        return EnvironmentSpec(kind="map", map=name, description=f"ROS map {name}"), {}
    reg = registry()
    if name in reg:
        spec = reg[name]
        return spec, ({"seed": 0} if spec.kind == "office" else {})
    match = _FAMILY.match(name)
    if match and match["base"] in reg:
        spec, n = reg[match["base"]], int(match["n"])
        if spec.kind == "office":
            return spec, {"seed": n}
        if spec.kind == "manhattan":
            if n < 1:
                raise LmslamError(f"environment '{name}': a Manhattan world needs at least 1 row")
            return spec, {"rows": n}
    if name == "synthetic":  # lmslam.learn.config.SYNTHETIC, which only `lmslam learn` runs
        why = ("the toy problem that only 'lmslam learn' runs, a learning test with no map to simulate or "
               "evaluate on: its log.csv and learning_curve.png show how its policy did, or evaluate the "
               "policy.json in a map environment (e.g. manhattan)")  # fmt: skip
        raise LmslamError(f"environment 'synthetic' is {why}")
    if Path(name).is_file():  # a path, but not a map YAML's: say what it is rather than list the names
        image = f"a map image: name the ROS map YAML whose image: is {Path(name).name}"
        raise LmslamError(f"environment '{name}' is {image if _is_image(name) else 'not a ROS map YAML'} "
                          "(.yaml or .yml)")  # fmt: skip
    families = [f"{k}-<seed>" for k, s in reg.items() if s.kind == "office"]
    families += [f"{k}-<rows>" for k, s in reg.items() if s.kind == "manhattan"]
    own = f" (tables of your own: a TOML file ${paths.ENVIRONMENTS_ENV} names)"
    own = "" if paths.own_registries() else own
    raise LmslamError(f"unknown environment '{name}'; known: {', '.join(list(reg) + families)}, "
                      f"or the path of a ROS map YAML{own}")


def description(name: str) -> str:
    """What the registry says of environment ``name``, right for a family member too: manhattan-3 is not
    the 6 x 6 world its table describes, so it says what it is and then what the table says."""
    spec, family = resolve(name)
    return _description(name, spec, family)


def _description(name: str, spec: EnvironmentSpec, family: dict[str, Any]) -> str:
    rows = family.get("rows")
    match = _FAMILY.match(name)
    if spec.kind != "manhattan" or rows is None or match is None or rows == spec.generator.get("rows", 6):
        return spec.description  # office-<seed> tables describe the whole family
    base = match["base"]
    resized = f"{base} resized to {rows} x {rows} blocks, its features in proportion"
    return f"{resized}. {base} itself: {spec.description}" if spec.description else resized


def _map_path(name: str, spec: EnvironmentSpec, data_dir: str | Path | None) -> Path:
    """Where the map YAML of ``spec`` is; MissingDataError says where it looked and why there."""
    assert spec.map is not None
    rel = Path(spec.map)
    if _is_yaml_path(name):
        if not rel.is_file():
            raise MissingDataError(f"map YAML not found: {rel.resolve()}")
        return rel
    if rel.is_absolute():  # a table's own (one of one's own registry, from its folder): its key names it
        if not rel.is_file():
            raise ConfigError("map", f"map YAML not found: {rel}")
        return rel
    root = paths.data_dir(data_dir)
    tried = paths.data_candidates()
    if root is None:
        looked = ", ".join(f"{path} ({origin})" for path, origin in tried)
        raise MissingDataError(
            f"environment '{name}' needs {spec.map} from the data folder, and there is none: set "
            f"${paths.DATA_ENV} to the folder holding maps/ (or, in Python, pass load_environment's "
            f"data_dir); not a folder: {looked}")
    where = "the data_dir argument" if data_dir is not None else next(o for p, o in tried if p == root)
    full = root / rel
    if not full.is_file():
        raise MissingDataError(f"environment '{name}': map file {full} not found (data folder {root}, "
                               f"from {where}; set ${paths.DATA_ENV} to the folder holding {rel.parts[0]}/)")
    return full


def _build_map(name: str, spec: EnvironmentSpec, family: dict[str, Any], data_dir: str | Path | None
               ) -> tuple[OccupancyMap, np.ndarray | None, dict[str, Any]]:
    """The map, the generator's exact places (None for real maps) and extra metadata."""
    if spec.kind == "manhattan":
        from lmslam.world.manhattan import ManhattanConfig, manhattan_world

        gen = dict(spec.generator)
        if "rows" in family:
            gen["rows"] = family["rows"]
        cfg = from_dict(ManhattanConfig, gen, prefix="generator")
        occ, exact = manhattan_world(cfg)
        return occ, exact, {"rows": cfg.rows}
    if spec.kind == "office":
        from lmslam.world.office import OfficeConfig, office_building

        generator = from_dict(OfficeConfig, spec.generator, prefix="generator")
        building = office_building(family.get("seed", 0), generator)
        return building.map, building.places, {"rooms": building.n_rooms, "building": family.get("seed", 0)}
    from lmslam.world.occupancy import load_occupancy_map

    path = _map_path(name, spec, data_dir)
    occ = load_occupancy_map(path, crop_m=spec.crop_m, resolution=spec.resolution, cleanup=spec.cleanup)
    return occ, None, {}


def _table_error(err: ConfigError, table: str, source: str | None) -> ConfigError:
    """``err``, of a check of environment table ``table`` made when it was built, by its full key, and with
    the line of registry file ``source`` that sets it (or the innermost table of it the file has: the
    count of a density, say) where the table is one of a file's."""
    key = qualified(table, err.key)
    if source is None:
        return ConfigError(key, err.why)
    data, parts = read_toml(source), key.split(".")
    given = next((".".join(parts[:i]) for i in range(len(parts), 0, -1) if sets(data, ".".join(parts[:i]))),
                 table)  # fmt: skip
    return in_file(ConfigError(key, err.why), source, at=given)


def _centres(occ: OccupancyMap, mask: np.ndarray) -> np.ndarray:
    """World xy (k, 2) of the centres of the connected pieces of ``mask``."""
    from scipy import ndimage as ndi

    lab, n = ndi.label(mask)
    if n == 0:
        return np.zeros((0, 2))
    rc = np.array(ndi.center_of_mass(mask, lab, range(1, n + 1)))
    return occ.to_world(np.floor(rc).astype(np.int64))


def _feature_count(spec: EnvironmentSpec, family: dict[str, Any], free_area: float) -> int:
    n = spec.features.n_for(free_area)
    if spec.kind == "manhattan" and "rows" in family and spec.features.count is not None:
        base_rows = int(spec.generator.get("rows", 6))
        n = int(round(spec.features.count * (family["rows"] / base_rows) ** 2))
    return n


def build_environment(name: str, spec: EnvironmentSpec, seed: int = 0, n_features: int | None = None,
                      data_dir: str | Path | None = None, family: dict[str, Any] | None = None,
                      table: tuple[str, str] | None = None) -> Environment:
    """Build an environment from a spec (uncached; :func:`load_environment` caches).

    ``meta`` holds: ``label``, ``source``, ``seed`` (of the features), ``doors`` and ``junctions``
    (world xy, (k, 2)), ``timings`` (seconds: ``map_s``, ``places_s``, ``total_s``), and where they
    apply ``regions`` (the classifier's region ids), ``exact_places`` (a generator's own labels),
    ``rows`` (Manhattan), ``rooms`` and ``building`` (office). ``table``: the registry table that
    defines it and its file (`defining_table`), whose key and line a value the build refuses is named by
    (else ``name``'s key alone)."""
    try:
        return _build(name, spec, seed, n_features, data_dir, family or {})
    except ConfigError as err:
        if err.key == "n_features":  # the caller's count, not the table's
            raise
        raise _table_error(err, *(table or (name, None))) from None


def _build(name: str, spec: EnvironmentSpec, seed: int, n_features: int | None, data_dir: str | Path | None,
           family: dict[str, Any]) -> Environment:
    from lmslam.world.places import classify_places

    t0 = time.perf_counter()
    occ, exact, meta = _build_map(name, spec, family, data_dir)
    t_map = time.perf_counter() - t0
    classes = tuple(Place[c.upper()] for c in spec.place_classes)
    doors = np.zeros((0, 2))
    junctions = np.zeros((0, 2))
    if spec.places == "exact" and exact is not None:
        places = exact
        junctions = _centres(occ, exact == Place.JUNCTION)
    else:
        fit = classify_places(occ.free, occ.resolution, spec.classifier, occ.origin_xy)
        places = fit.places_
        doors = np.array([d.xy for d in fit.doors_]).reshape(-1, 2)
        junctions = np.array([j.xy for j in fit.junctions_]).reshape(-1, 2)
        meta["regions"] = fit.regions_
        if exact is not None:
            meta["exact_places"] = exact
    places = restrict_places(places, classes)
    t_places = time.perf_counter() - t0 - t_map
    free_area = float(occ.free.sum()) * occ.resolution**2
    n = _feature_count(spec, family, free_area) if n_features is None else int(n_features)
    if n < 0:
        raise ConfigError("n_features", f"must be >= 0, got {n}")
    # Same seed, same features; different environments draw independently. A map YAML draws by its file
    # name, not its full path: the same map gives the same features wherever the data folder lives.
    stream = zlib.crc32(environment_label(name).encode())
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), stream]))
    try:
        features = sample_features(occ, n, rng, spec.features.min_separation_m, spec.features.min_clearance_m)
    except ConfigError as err:
        if n_features is None or err.key != "features.count":
            raise
        raise ConfigError("n_features", err.why) from None
    for arr in (occ.free, places, features):
        arr.flags.writeable = False
    meta.update(label=environment_title(name), source=occ.source, seed=int(seed), doors=doors,
                junctions=junctions,
                timings={"map_s": t_map, "places_s": t_places, "total_s": time.perf_counter() - t0})
    return Environment(name=name, map=occ, places=places, features=features, place_classes=classes,
                       description=_description(name, spec, family), meta=meta)


@functools.lru_cache(maxsize=32)
def _cached(name: str, seed: int, n_features: int | None, root: str | None,
            data_dir: str | None, own: tuple[Path, ...]) -> Environment:
    """Keyed on the data folder actually used (``root``) and one's own registry files (``own``, where the
    name may be defined); ``data_dir`` is what the caller passed."""
    spec, family = resolve(name)
    return build_environment(name, spec, seed, n_features, data_dir, family, defining_table(name))


def load_environment(name_or_yaml_path: str, seed: int = 0, n_features: int | None = None,
                     data_dir: str | Path | None = None) -> Environment:
    """The environment called ``name_or_yaml_path`` with features drawn from ``seed``; ``n_features``
    overrides the registry's count. Cached per process on (name, seed, n_features, data folder): the
    arrays of the returned Environment are read-only and shared."""
    name = canonical_name(str(name_or_yaml_path))
    spec, _ = resolve(name)  # unknown names fail here, before anything is cached
    root = paths.data_dir(data_dir) if spec.kind == "map" and not _is_yaml_path(name) else None
    return _cached(name, int(seed), n_features, str(root) if root is not None else None,
                   str(data_dir) if data_dir is not None else None, paths.own_registries())
