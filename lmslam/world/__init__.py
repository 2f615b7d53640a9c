"""lmslam.world: maps, place classes and features, everything an episode runs in.

``load_environment("manhattan")``, ``load_environment("intel-a")``, ``load_environment("office-3")`` or
``load_environment("path/to/map.yaml")`` give an :class:`Environment`; ``list_environments()`` the names
of ``data/environments.toml``.
"""

from lmslam.world.features import FeatureConfig, sample_features
from lmslam.world.manhattan import ManhattanConfig, manhattan_world
from lmslam.world.occupancy import CleanupConfig, load_occupancy_map, read_map_yaml, read_ros_map
from lmslam.world.office import OfficeBuilding, OfficeConfig, office_building
from lmslam.world.places import (
    PlaceClassifier,
    PlaceConfig,
    classify_places,
    place_fractions,
    restrict_places,
)
from lmslam.world.registry import (
    EnvironmentSpec,
    build_environment,
    environment_label,
    environment_title,
    list_environments,
    load_environment,
    resolve,
)
from lmslam.world.types import NO_PLACE, Environment, OccupancyMap, Place

__all__ = [
    "NO_PLACE",
    "CleanupConfig",
    "Environment",
    "EnvironmentSpec",
    "FeatureConfig",
    "ManhattanConfig",
    "OccupancyMap",
    "OfficeBuilding",
    "OfficeConfig",
    "Place",
    "PlaceClassifier",
    "PlaceConfig",
    "build_environment",
    "environment_label",
    "environment_title",
    "classify_places",
    "list_environments",
    "load_environment",
    "load_occupancy_map",
    "manhattan_world",
    "office_building",
    "place_fractions",
    "read_map_yaml",
    "read_ros_map",
    "resolve",
    "restrict_places",
    "sample_features",
]
