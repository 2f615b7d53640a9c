"""Named environments: the registry, the data folder, caching, and the errors a user can run into."""

import os
import pickle
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lmslam.errors import ConfigError, LmslamError, LmslamWarning, MissingDataError
from lmslam.paths import data_candidates, data_dir
from lmslam.world import registry as reg
from lmslam.world.places import place_fractions
from lmslam.world.registry import (
    description,
    environment_label,
    environment_title,
    list_environments,
    load_environment,
    resolve,
)
from lmslam.world.types import Place

HAVE_MAPS = data_dir() is not None and (data_dir() / "maps" / "intel" / "intel.yaml").is_file()  # type: ignore[operator]


@pytest.fixture()
def no_data(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh machine: no $LMSLAM_DATA, no ../shared/data, an empty process cache."""
    monkeypatch.delenv("LMSLAM_DATA", raising=False)
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    reg._cached.cache_clear()
    yield work
    reg._cached.cache_clear()


def test_registry_names() -> None:
    names = list_environments()
    assert names[:6] == ["manhattan", "intel-a", "intel-b", "fr079-a", "fr079-b", "fr101"]
    assert "office" in names
    assert "FR106" in reg.registry()["fr101"].description


def test_manhattan_and_offices_need_no_data_folder(no_data: Path) -> None:
    assert data_dir() is None
    env = load_environment("manhattan")
    assert env.features.shape == (96, 2) and env.place_classes == (Place.CORRIDOR, Place.JUNCTION)
    assert set(np.unique(env.places[env.map.free]).tolist()) == {Place.CORRIDOR, Place.JUNCTION}
    office = load_environment("office-3")
    assert office.meta["building"] == 3 and office.meta["seed"] == 0 and len(office.meta["doors"]) > 5
    assert place_fractions(office.places)["room"] > 0.5
    assert np.array_equal(load_environment("office").map.free, load_environment("office-0").map.free)


def test_missing_map_names_file_and_data_folder(no_data: Path, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(MissingDataError) as info:
        load_environment("intel-a")
    msg = str(info.value)
    assert "maps/intel/intel.yaml" in msg and "$LMSLAM_DATA" in msg
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(MissingDataError) as info:
        load_environment("fr079-a", data_dir=empty)
    assert str(empty / "maps" / "fr079" / "fr079_full.yaml") in str(info.value)
    monkeypatch.setenv("LMSLAM_DATA", str(empty))
    with pytest.raises(MissingDataError, match=r"from \$LMSLAM_DATA"):
        load_environment("fr101")
    monkeypatch.setenv("LMSLAM_DATA", str(tmp_path / "typo"))  # set, but no folder: said, not skipped
    with pytest.raises(MissingDataError, match=r"not a folder: .*typo \(\$LMSLAM_DATA\), .* \(the default\)"):
        load_environment("fr101")


def test_unknown_name_lists_known_ones() -> None:
    with pytest.raises(LmslamError) as info:
        load_environment("atlantis")
    msg = str(info.value)
    for name in ("manhattan", "intel-a", "fr101", "office-<seed>", "manhattan-<rows>"):
        assert name in msg
    with pytest.raises(LmslamError, match="unknown environment 'fr079-c'"):
        resolve("fr079-c")


def test_a_file_that_is_no_map_yaml_is_said_to_be_so(tmp_path: Path) -> None:
    """The map's image, or a YAML under another suffix, was 'unknown environment' and the list of names."""
    image, text = tmp_path / "lab.pgm", tmp_path / "lab.txt"
    image.write_bytes(b"P5\n1 1\n255\n\x00")
    text.write_text("image: lab.pgm\n")
    with pytest.raises(LmslamError) as info:
        resolve(str(image))
    assert str(info.value) == (f"environment '{image}' is a map image: name the ROS map YAML whose image: is "
                               "lab.pgm (.yaml or .yml)")  # fmt: skip
    with pytest.raises(LmslamError) as info:
        resolve(str(text))
    assert str(info.value) == f"environment '{text}' is not a ROS map YAML (.yaml or .yml)"
    with pytest.raises(LmslamError, match="unknown environment"):  # a name, or a path that is not there
        resolve(str(tmp_path / "gone.pgm"))


def test_a_resized_manhattan_says_what_it_is_before_what_its_table_says() -> None:
    """manhattan-3 is not the 6 x 6 world with 96 features of its registry table: its description says so
    first; the table's own environment, and an office-<seed>, whose table describes the family, as before."""
    table = resolve("manhattan")[0].description
    assert table.startswith("The paper's Manhattan-like world") and "6 x 6 blocks" in table
    small = load_environment("manhattan-3")
    assert small.description == description("manhattan-3")
    resized = "manhattan resized to 3 x 3 blocks, its features in proportion"
    assert small.description == f"{resized}. manhattan itself: {table}"
    assert load_environment("manhattan").description == description("manhattan-6") == table
    assert load_environment("office-3").description == resolve("office")[0].description


def test_families() -> None:
    spec, family = resolve("office-42")
    assert spec.kind == "office" and family == {"seed": 42}
    env = load_environment("manhattan-3")
    assert env.meta["rows"] == 3 and env.features.shape[0] == round(96 * (3 / 6) ** 2)


def test_same_seed_same_environment_and_cache() -> None:
    a = load_environment("manhattan", seed=5)
    assert load_environment("manhattan", seed=5) is a
    b = load_environment("manhattan", seed=6)
    assert not np.array_equal(a.features, b.features)
    reg._cached.cache_clear()
    assert np.array_equal(load_environment("manhattan", seed=5).features, a.features)
    assert load_environment("manhattan", n_features=10).features.shape == (10, 2)
    with pytest.raises(ValueError):
        a.features[0, 0] = 1.0  # shared through the cache: read-only


def test_cached_metadata_is_read_only_and_pickles() -> None:
    office = load_environment("office-3")
    meta = office.meta
    with pytest.raises(TypeError):
        meta["building"] = 4  # type: ignore[index]
    with pytest.raises(TypeError):
        meta["timings"]["total_s"] = 0.0  # nested dicts too
    with pytest.raises(ValueError):
        meta["doors"][0, 0] = 0.0
    assert load_environment("office-3").meta["building"] == 3 and "regions" in meta
    back = pickle.loads(pickle.dumps(office))
    assert dict(back.meta).keys() == dict(meta).keys() and back.meta["building"] == 3
    assert np.array_equal(back.meta["regions"], meta["regions"]) and back.digest() == office.digest()


def two_rooms(folder: Path) -> Path:
    """A ROS map of two 5 x 5 m rooms, a 1 m door in the 0.2 m wall between them; its YAML."""
    img = np.full((100, 200), 254, dtype=np.uint8)
    img[:, 98:102] = 0
    img[40:60, 98:102] = 254
    Image.fromarray(img).save(folder / "two.pgm")
    yaml = folder / "two.yaml"
    yaml.write_text("image: two.pgm\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\nnegate: 0\n"
                    "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return yaml


def test_yaml_path_environment(tmp_path: Path) -> None:
    yaml = two_rooms(tmp_path)
    env = load_environment(str(yaml))
    assert env.map.origin_xy == (-1.0, 2.0) and env.map.resolution == 0.05
    assert len(env.meta["doors"]) == 1
    assert env.features.shape[0] == round(0.15 * env.map.free.sum() * 0.05**2)
    assert env.place_at(np.array([-1.0 + 5.0, 2.0 + 2.5])) == Place.DOORWAY
    with pytest.raises(MissingDataError):
        load_environment(str(tmp_path / "nothere.yaml"))
    # the same map elsewhere draws the same features (they are seeded by the file name, not the path)
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    for name in ("two.pgm", "two.yaml"):
        (moved / name).write_bytes((tmp_path / name).read_bytes())
    assert np.array_equal(load_environment(str(moved / "two.yaml")).features, env.features)


def test_bad_registry_tables(tmp_path: Path) -> None:
    bad = tmp_path / "envs.toml"
    bad.write_text('[x]\nkind = "map"\n')
    with pytest.raises(ConfigError, match="x.map"):
        reg.registry(bad)
    bad.write_text('[y]\nkind = "manhattan"\ncolour = "red"\n')
    with pytest.raises(ConfigError, match=f"y.colour.*unknown key.*\\({re.escape(str(bad))}:3\\)$"):
        reg.registry(bad)  # the file and line: a user edits the registry to add a map
    bad.write_text('[z]\nkind = "office"\nplace_classes = ["kitchen"]\n')
    with pytest.raises(ConfigError, match=f"z.place_classes.*\\({re.escape(str(bad))}:3\\)$"):
        reg.registry(bad)
    bad.write_text('[w]\nkind = "office"\n[w.features]\ncount = 5\ndensity_per_m2 = 0.3\n')  # which one?
    both = f"w.features.density_per_m2.*not both \\({re.escape(str(bad))}:5\\)$"
    with pytest.raises(ConfigError, match=both):
        reg.registry(bad)


@pytest.mark.skipif(not HAVE_MAPS, reason="no real maps in the data folder")
@pytest.mark.parametrize("name", ["intel-a", "intel-b", "fr079-a", "fr079-b", "fr101"])
def test_real_environments(name: str) -> None:
    env = load_environment(name)
    frac = place_fractions(env.places)
    free_area = env.map.free.sum() * env.map.resolution**2
    assert env.map.resolution == pytest.approx(0.1)
    assert 100.0 < free_area < 800.0
    assert frac["room"] > 0.1 and frac["corridor"] > 0.1 and frac["doorway"] > 0.0
    assert len(env.meta["doors"]) >= 3
    assert env.map.is_free(env.features).all()


def test_environment_label_names_a_map_yaml_by_its_file() -> None:
    assert environment_label("/data/maps/mit_csail/csail.yaml") == "csail"
    assert environment_label("maps/fr079/fr079_full.YML") == "fr079_full"
    assert environment_label("fr079-a") == "fr079-a" and environment_label("manhattan-8") == "manhattan-8"
def test_environment_title_is_the_papers_name_where_the_registry_gives_one() -> None:
    assert environment_title("fr079-a") == "FR079 A" and environment_title("manhattan") == "Manhattan"
    assert environment_title("office") == "Office" and environment_title("office-3") == "office-3"
    assert environment_title("manhattan-8") == "manhattan-8"
    assert environment_title("/data/maps/mit_csail/csail.yaml") == "csail"




@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('kind = "office"\n[mine.features]\ndensity_per_m2 = nan\n', "mine.features.density_per_m2"),
        ('kind = "office"\n[mine.features]\nmin_separation_m = nan\n', "mine.features.min_separation_m"),
        ('kind = "office"\n[mine.cleanup]\nspeck_area_m2 = nan\n', "mine.cleanup.speck_area_m2"),
        ('kind = "office"\n[mine.classifier]\nlaser_range_m = inf\n', "mine.classifier.laser_range_m"),
        ('kind = "map"\nmap = "x.yaml"\nresolution = -0.1\n', "mine.resolution"),
        ('kind = "map"\nmap = "x.yaml"\nresolution = 0\n', "mine.resolution"),
        ('kind = "map"\nmap = "x.yaml"\nresolution = nan\n', "mine.resolution"),
    ],
)
def test_bad_values_of_an_own_table_name_their_key(tmp_path: Path, table: str, key: str) -> None:
    """A table a user adds to environments.toml: NaN and inf are one error naming the key, not numpy's."""
    path = tmp_path / "envs.toml"
    path.write_text(f"[mine]\n{table}")
    with pytest.raises(ConfigError) as info:
        reg.registry(path)
    assert info.value.key == key


@pytest.mark.parametrize(
    ("kind", "generator", "key"),
    [("manhattan", {"block_m": float("inf")}, "mine.generator.block_m"),
     ("manhattan", {"street_m": float("inf")}, "mine.generator.street_m"),
     ("manhattan", {"wall_m": float("inf")}, "mine.generator.wall_m"),
     ("office", {"merge_prob": float("nan")}, "mine.generator.merge_prob"),
     ("office", {"link_prob": -1.0}, "mine.generator.link_prob"),
     ("office", {"door_zone_m": float("nan")}, "mine.generator.door_zone_m")],
)
def test_bad_generator_values_name_their_key(kind: str, generator: dict, key: str) -> None:
    spec = reg.EnvironmentSpec(kind=kind, generator=generator)  # type: ignore[arg-type]
    with pytest.raises(ConfigError) as info:
        reg.build_environment("mine", spec)
    assert info.value.key == key


@pytest.mark.parametrize("resolution", [0.01, 0.049])
def test_a_resolution_finer_than_the_maps_own_is_refused(tmp_path: Path, resolution: float) -> None:
    """It was ignored: the map was used at its own 0.05 m (0.07, not a whole multiple, was refused)."""
    Image.fromarray(np.full((40, 40), 254, dtype=np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    path = tmp_path / "envs.toml"
    yaml = (tmp_path / "m.yaml").as_posix()
    path.write_text(f"[mine]\nkind = 'map'\nmap = '{yaml}'\nresolution = {resolution}\n")
    spec = reg.registry(path)["mine"]
    with pytest.raises(ConfigError, match="finer than") as info:
        reg.build_environment("mine", spec)
    assert info.value.key == "mine.resolution"


def test_an_own_map_table_applies_its_crop_and_cleanup_without_a_data_folder(no_data: Path,
                                                                            tmp_path: Path) -> None:
    """A table with an absolute map path needs no data folder; its crop_m and cleanup reach the map."""
    img = np.full((40, 40), 254, dtype=np.uint8)
    img[20, 20] = 0  # a 1-cell speck, which the default cleanup would fill
    Image.fromarray(img).save(tmp_path / "m.pgm")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    path = tmp_path / "envs.toml"
    yaml = (tmp_path / "m.yaml").as_posix()
    path.write_text(f"[mine]\nkind = 'map'\nmap = '{yaml}'\ncrop_m = [0.5, 0.5, 1.5, 1.5]\n"
                    "[mine.cleanup]\nspeck_area_m2 = 0.0\nopen_radius_m = 0.0\n")
    env = reg.build_environment("mine", reg.registry(path)["mine"])
    assert env.map.shape == (20, 20) and env.map.origin_xy == pytest.approx((0.5, 0.5))
    assert not env.map.is_free(np.array([20.5 * 0.05, 19.5 * 0.05]))  # image row 20 is map row 19


def test_every_shipped_table_stays_valid() -> None:
    assert reg.registry() and all(reg.build_environment(name, reg.registry()[name]).features.size
                                  for name in ("manhattan", "office"))


def test_the_default_data_folder_is_shared_data_beside_the_working_directory(no_data: Path) -> None:
    shared = no_data.parent / "shared" / "data"
    shared.mkdir(parents=True)
    assert data_dir() is not None and data_dir().resolve() == shared.resolve()  # type: ignore[union-attr]
    assert data_dir(no_data) == no_data  # an explicit folder first


def test_an_empty_lmslam_data_counts_as_unset(no_data: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("LMSLAM_DATA", "")
    assert [where for _, where in data_candidates()] == ["the default"]
    assert data_dir() is None


def test_a_file_named_by_lmslam_data_is_no_data_folder(no_data: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    file = no_data / "data.txt"
    file.write_text("")
    monkeypatch.setenv("LMSLAM_DATA", str(file))
    assert data_dir() is None


def test_a_missing_lmslam_data_folder_read_past_is_warned_of(no_data: Path, tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """A typo in $LMSLAM_DATA read the default folder's maps without a word."""
    default = tmp_path / "a" / "shared" / "data"
    default.mkdir(parents=True)
    monkeypatch.setenv("LMSLAM_DATA", str(tmp_path / "typo"))
    with pytest.warns(LmslamWarning, match=r"\$LMSLAM_DATA names .*typo, which is not a folder: reading .*"
                                           r"shared/data \(the default\) instead"):
        assert data_dir() == default
    monkeypatch.setenv("LMSLAM_DATA", str(default))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert data_dir() == default  # a folder that is there: nothing to say


@pytest.mark.parametrize(
    ("table", "name", "key", "line"),
    [
        ('kind = "manhattan"\n[mine.generator]\nrows = 0\n', "mine", "mine.generator.rows", 5),
        ('kind = "office"\n[mine.generator]\ncolour = 3\n', "mine-4", "mine.generator.colour", 5),
        ('kind = "manhattan"\n[mine.features]\ncount = 5000\n', "mine-2", "mine.features.count", 5),
        ('kind = "map"\nmap = "maps/two.yaml"\n[mine.features]\ndensity_per_m2 = 40.0\n', "mine",
         "mine.features.count", 5),  # the count of a density: its table's line
        ('kind = "manhattan"\n[mine.features]\nmin_clearance_m = 5.0\n', "mine",
         "mine.features.min_clearance_m", 5),
        ('kind = "map"\nmap = "maps/two.yaml"\ncrop_m = [50.0, 50.0, 60, 60]\n', "mine", "mine.crop_m", 5),
        ('kind = "map"\nmap = "maps/two.yaml"\nresolution = 0.01\n', "mine", "mine.resolution", 5),
        ('kind = "map"\nmap = "maps/nope.yaml"\n', "mine", "mine.map", 4),  # a map that is not there
    ],
)
def test_what_an_own_table_is_refused_when_built_names_its_file_and_line(
        no_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, table: str, name: str, key: str,
        line: int) -> None:
    """Values the table's own checks pass but its building refuses (a generator's, a crop off the map, more
    features than fit) named the key alone: the file was left to guess among one's registry files."""
    (tmp_path / "maps").mkdir()
    two_rooms(tmp_path / "maps")
    own = tmp_path / "envs.toml"
    own.write_text(f"# my floors\n[mine]\n{table}")
    monkeypatch.setenv("LMSLAM_ENVIRONMENTS", str(own))
    with pytest.raises(ConfigError) as info:
        load_environment(name)
    assert info.value.key == key and str(info.value).endswith(f" ({own}:{line})")
    if "count" in key:  # a count the caller gives is the caller's, not the table's
        with pytest.raises(ConfigError) as info:
            load_environment(name, n_features=5000)
        assert info.value.key == "n_features" and str(own) not in str(info.value)


def test_own_registry_files_name_ones_own_maps(no_data: Path, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """$LMSLAM_ENVIRONMENTS adds tables without editing the shipped file: a relative map is found from the
    file's folder, whatever the working folder; a name the shipped file has, or a file that is not there,
    is one clear error."""
    maps = tmp_path / "mine" / "maps"
    maps.mkdir(parents=True)
    two_rooms(maps)
    own = tmp_path / "mine" / "envs.toml"
    own.write_text('[two-rooms]\nkind = "map"\nlabel = "Two rooms"\nmap = "maps/two.yaml"\n'
                   'place_classes = ["room", "doorway"]\n')
    with pytest.raises(LmslamError, match=r"unknown environment 'two-rooms'.*\$LMSLAM_ENVIRONMENTS names\)$"):
        load_environment("two-rooms")
    monkeypatch.setenv("LMSLAM_ENVIRONMENTS", str(own))
    assert list_environments()[-1] == "two-rooms" and "manhattan" in list_environments()
    env = load_environment("two-rooms")  # from no_data's working folder, not the file's
    assert env.meta["source"] == str(maps / "two.yaml") and env.meta["label"] == "Two rooms"
    assert env.place_classes == (Place.ROOM, Place.DOORWAY) and len(env.meta["doors"]) == 1
    clash = tmp_path / "clash.toml"
    clash.write_text('[other]\nkind = "office"\n\n[manhattan]\nkind = "manhattan"\n')
    monkeypatch.setenv("LMSLAM_ENVIRONMENTS", os.pathsep.join([str(own), str(clash)]))
    said = r"'manhattan': .*environments.toml has an environment of that name already: give yours another"
    with pytest.raises(ConfigError, match=rf"{said} name \({re.escape(str(clash))}:4\)$"):
        load_environment("two-rooms")
    monkeypatch.setenv("LMSLAM_ENVIRONMENTS", str(tmp_path / "typo.toml"))
    with pytest.raises(MissingDataError, match=r"\$LMSLAM_ENVIRONMENTS names .*typo.toml, which is not a "):
        load_environment("manhattan")
    monkeypatch.delenv("LMSLAM_ENVIRONMENTS")
    with pytest.raises(LmslamError, match="unknown environment 'two-rooms'"):
        load_environment("two-rooms")  # not kept from the cache of the run that had it
