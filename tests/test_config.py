import re
from dataclasses import dataclass, field

import pytest

from lmslam.config import (
    NEUTRAL_DEFAULT,
    check_seed,
    from_dict,
    identity,
    load,
    locating,
    parse_override,
    qualified,
    read_toml,
    set_dotted,
)
from lmslam.errors import ConfigError, DataFormatError, MissingDataError


@dataclass(frozen=True)
class _Inner:
    x: float = 0.0
    pair: tuple[float, float] = (0.0, 0.0)
    maybe: float | None = 1.0
    later: float = field(default=2.0, metadata=NEUTRAL_DEFAULT)


@dataclass(frozen=True)
class _Outer:
    a: _Inner = field(default_factory=_Inner)
    b: _Inner = field(default_factory=_Inner)


def test_a_config_with_a_byte_order_mark_reads(tmp_path):
    path = tmp_path / "config.toml"
    path.write_bytes(b"\xef\xbb\xbf[sim]\nmarkers = 1\n")  # as some Windows editors save UTF-8
    assert read_toml(path) == {"sim": {"markers": 1}}


@pytest.mark.parametrize(
    ("content", "why"),
    [(b"a = [1,\n", r"invalid TOML"), (b"\xff\xfe garbage\n", "not UTF-8 text"), (None, "is a folder")],
)
def test_an_unreadable_config_is_one_error_naming_the_file(tmp_path, content, why):
    path = tmp_path / "config.toml"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    with pytest.raises(DataFormatError, match=why) as err:
        read_toml(path)
    assert err.value.path == str(path)
    with pytest.raises(MissingDataError, match="not found"):
        read_toml(tmp_path / "missing.toml")


def test_an_override_is_read_as_toml_and_a_broken_list_says_why():
    from lmslam.config import parse_override
    from lmslam.errors import ConfigError

    assert parse_override("a.b=3") == ("a.b", 3)
    assert parse_override('a=["x", "y"]') == ("a", ["x", "y"])
    assert parse_override("policy=never") == ("policy", "never")  # a bare word is a string
    for raw in ("[ours, never]", "[ours"):
        with pytest.raises(ConfigError, match="need quotes"):
            parse_override(f"evaluation.approaches={raw}")
    for text in ("=3", ".a=1", "a..b=1", "a.=1", "episodes"):  # an empty name was blamed on the file
        with pytest.raises(ConfigError) as info:
            parse_override(text)
        assert str(info.value).startswith(f"config key '{text}': an override must look like key=value")


def test_a_bad_value_in_a_config_file_names_the_file_and_line_and_an_override_does_not(tmp_path):
    from lmslam.config import load
    from lmslam.learn.config import LearnConfig

    path = tmp_path / "learn.toml"
    path.write_text('episodes = 10\n\n[policy]\ntau = "hot"\n')
    with pytest.raises(ConfigError, match=rf"'policy.tau': expected a number, got 'hot' \({path}:4\)"):
        load(LearnConfig, path)
    with pytest.raises(ConfigError) as info:
        load(LearnConfig, path, {"policy.tau": "x"})
    assert str(path) not in str(info.value)  # the override, not the file, holds the bad value
    from lmslam.sim.episode import EpisodeConfig

    path.write_text('[slam]\nassociation = "nn"\n')
    with pytest.raises(ConfigError) as info:  # one element of an overriding list: the override's too
        load(EpisodeConfig, path, {"slam.odometry_noise_scale": ["a", 1, 1]})
    assert info.value.key == "slam.odometry_noise_scale[0]" and str(path) not in str(info.value)


def test_an_unknown_key_says_where_the_config_nests_it(tmp_path):
    from lmslam.config import load
    from lmslam.learn.config import LearnConfig

    path = tmp_path / "learn.toml"
    path.write_text("episodes = 10\n[slam]\nconfidence = 0.9\n")
    with pytest.raises(ConfigError, match=rf"did you mean 'episode.slam'\? \({path}:2\)"):
        load(LearnConfig, path)
    with pytest.raises(ConfigError, match=r"'episode.detector': .*did you mean 'episode.sim.detector'\?"):
        load(LearnConfig, None, {"episode.detector.radius": 1.0})


def test_differences_of_nested_configs_by_dotted_key() -> None:
    from lmslam.config import differences

    a = {"sim": {"battery": {"capacity_m": 60.0}, "markers": 5}, "old": 1}
    b = {"sim": {"battery": {"capacity_m": 150.0}, "markers": 5}, "new": 2}
    assert differences(a, b) == [("new", None, 2), ("old", 1, None), ("sim.battery.capacity_m", 60.0, 150.0)]
    assert differences(a, b, common=True) == [("sim.battery.capacity_m", 60.0, 150.0)]
    assert differences(a, a) == []


def test_check_number_rejects_nan_inf_and_out_of_range_naming_the_key() -> None:
    from lmslam.config import check_number

    assert check_number("a.b", 2, above=0.0) == 2.0 and check_number("a.b", 1.0, at_least=0, at_most=1) == 1.0
    for value in (float("nan"), float("inf"), -float("inf"), 10**400, True, "1", None):
        with pytest.raises(ConfigError, match="'a.b': must be a finite number, got") as info:
            check_number("a.b", value)
        assert info.value.key == "a.b"
    with pytest.raises(ConfigError, match=r"must be a finite number > 0, got 0\.0"):
        check_number("a.b", 0.0, above=0.0)
    with pytest.raises(ConfigError, match=r"must be a finite number >= 0 and <= 1, got nan"):
        check_number("a.b", float("nan"), at_least=0.0, at_most=1.0)


@pytest.mark.parametrize(
    ("cls_path", "key", "shown"),
    [
        ("lmslam.learn.config:LearnConfig", "tolerance", "tolerance"),
        ("lmslam.policy.density:DensityParams", "marker_bandwidth", "density.marker_bandwidth"),
        ("lmslam.sim.episode:EvaluationConfig", "relation_distance_m", "evaluation.relation_distance_m"),
        ("lmslam.sim.replay_deployment:ReplayDeploymentConfig", "decision_every_m",
         "deployment.decision_every_m"),
    ],
)
def test_an_infinite_length_or_tolerance_is_refused_by_its_key(cls_path: str, key: str, shown: str) -> None:
    """Infinity passed their `> 0` checks: a tolerance that resolves every pair at once, a flat kernel, a
    relation that spans no pose pair (NaN errors), a decision that never comes."""
    from lmslam.plugins import load

    with pytest.raises(ConfigError, match=f"'{shown}'"):
        load(cls_path, "test")(**{key: float("inf")})


def test_a_seed_may_be_zero_but_not_negative() -> None:
    assert check_seed("seed", 0) == 0
    with pytest.raises(ConfigError, match=r"'seed': a seed must be an integer >= 0, got -1"):
        check_seed("seed", -1)


def test_a_key_set_in_several_tables_names_the_line_of_its_own_table(tmp_path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[a]\nx = 1.0\n\n[b]\nx = "bad"\n')
    line_5 = r"'b.x': expected a number, got 'bad' \(" + re.escape(f"{path}:5)")
    with pytest.raises(ConfigError, match=line_5):
        load(_Outer, path)
    path.write_text('a.x = 1.0\n"b" . x = "bad"\n')  # dotted keys, one quoted
    with pytest.raises(ConfigError, match=re.escape(f"({path}:2)")):
        load(_Outer, path)


@dataclass(frozen=True)
class _Run:
    episode: _Outer = field(default_factory=_Outer)
    runs: int = 1


def test_a_check_after_loading_names_the_file_and_line_that_set_the_value_it_refuses(tmp_path) -> None:
    """A check made once the world is built knows only its part of the config ('a.x' of the episode):
    the error names the full key, and the file's line where the file set it, else the key alone."""
    path = tmp_path / "run.toml"
    path.write_text("runs = 3\n\n[episode.a]\nx = 9.0\n")

    def refused(key: str, overrides: tuple[str, ...] = ()) -> ConfigError:
        with pytest.raises(ConfigError) as info, locating(_Run, path, overrides, tables=("", "episode")):
            raise ConfigError(key, "the map refuses it")
        return info.value

    assert str(refused("a.x")) == f"config key 'episode.a.x': the map refuses it ({path}:4)"
    assert str(refused("runs")) == f"config key 'runs': the map refuses it ({path}:1)"
    assert str(refused("b.x")) == "config key 'episode.b.x': the map refuses it"  # a default: not the file's
    assert str(refused("a.x", ("episode.a.x",))) == "config key 'episode.a.x': the map refuses it"  # --set
    assert str(refused("policy")) == "config key 'policy': the map refuses it"  # not a key of the config
    with pytest.raises(ConfigError, match=r"^config key 'episode.a.x': the map refuses it$"), \
            locating(_Run, None, tables=("", "episode")):
        raise ConfigError("a.x", "the map refuses it")  # no file: the defaults and overrides alone


def test_qualified_joins_on_the_longest_overlap() -> None:
    assert qualified("episode.slam", "robust_scale") == "episode.slam.robust_scale"
    assert qualified("episode.evaluation", "evaluation.runs") == "episode.evaluation.runs"
    assert qualified("x.a.a", "a.a.y") == "x.a.a.y"


def test_an_override_value_may_hold_an_equals_sign() -> None:
    assert parse_override('a.name="x=y"') == ("a.name", "x=y")


def test_an_override_below_a_value_that_is_not_a_table_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"'a.b': 'a' is not a table"):
        set_dotted({"a": 1}, "a.b", 2)


def test_typed_fields_refuse_wrong_lengths_and_booleans_and_take_none_where_optional() -> None:
    with pytest.raises(ConfigError, match=r"'a.pair': expected 2 values, got 3"):
        from_dict(_Outer, {"a": {"pair": [1.0, 2.0, 3.0]}})
    with pytest.raises(ConfigError, match=r"'b.x': expected a number, got True"):
        from_dict(_Outer, {"b": {"x": True}})
    assert from_dict(_Outer, {"a": {"maybe": None}}).a.maybe is None


def test_identity_leaves_out_a_neutral_option_only_at_its_default() -> None:
    assert "later" not in identity(_Inner())
    assert identity(_Inner(later=3.0))["later"] == 3.0


def test_replace_changes_nested_keys_and_names_a_bad_one_in_full() -> None:
    """``lmslam.config.replace`` is ``--set`` in Python: a typo or a refused value is one ConfigError naming
    the dotted key, not an AttributeError or TypeError from dataclasses."""
    from lmslam.config import replace
    from lmslam.sim.episode import EpisodeConfig

    config = replace(EpisodeConfig(), **{"sim.detector.radius": 1.0, "slam.confidence": 0.9})
    assert config.sim.detector.radius == 1.0 and config.slam.confidence == 0.9
    assert config.sim.battery == EpisodeConfig().sim.battery
    known = r"\(known: battery, .*step_length\)$"
    with pytest.raises(ConfigError, match=rf"^config key 'sim\.sensor': unknown key {known}"):
        replace(EpisodeConfig(), **{"sim.sensor.radius": 1.0})
    with pytest.raises(ConfigError, match=r"^config key 'sim\.battery\.capacity': unknown key"):
        replace(EpisodeConfig(), **{"sim.battery.capacity": 30.0})
    with pytest.raises(ConfigError, match=r"^config key 'sim\.battery\.capacity_m': must be a finite number"):
        replace(EpisodeConfig(), **{"sim.battery.capacity_m": -3.0})
    with pytest.raises(ConfigError, match=r"^config key 'sim\.step_length': is a value \(.*\), not a table"):
        replace(EpisodeConfig(), **{"sim.step_length.x": 1.0})


@dataclass(frozen=True)
class _Shipped:
    """A config whose default for a table is not that table's class defaults (as a driver's Evaluation)."""

    a: _Inner = field(default_factory=lambda: _Inner(x=5.0, pair=(1.0, 2.0)))
    deep: _Outer = field(default_factory=lambda: _Outer(b=_Inner(x=7.0)))


def test_a_table_that_sets_some_keys_keeps_the_others_of_its_fields_default() -> None:
    """Not the table class's defaults: a driver's partial [evaluation] kept Evaluation's two front ends,
    which the sweeps refuse, where the driver's default has one."""
    cfg = from_dict(_Shipped, {"a": {"pair": [3.0, 4.0]}, "deep": {"b": {"maybe": None}}})
    assert cfg.a == _Inner(x=5.0, pair=(3.0, 4.0))
    assert cfg.deep == _Outer(b=_Inner(x=7.0, maybe=None))
    assert from_dict(_Shipped, {}) == _Shipped()
    with pytest.raises(ConfigError, match=r"^config key 'deep\.b\.pair': expected 2 values, got 1"):
        from_dict(_Shipped, {"deep": {"b": {"pair": [1.0]}}})
