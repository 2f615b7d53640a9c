import pickle

import pytest

from lmslam.errors import ConfigError, DataFormatError, MissingDataError


@pytest.mark.parametrize(
    "error",
    [ConfigError("slam.association", "unknown method"), DataFormatError("a.g2o", 7, "bad"),
     DataFormatError("m.yaml", None, "no image"), MissingDataError("maps/x.yaml not found")],  # fmt: skip
)
def test_errors_survive_the_trip_from_a_worker_process(error):
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error) and vars(back) == vars(error)


def test_a_config_error_names_a_key_or_a_command_line_option():
    assert str(ConfigError("slam.association", "unknown")) == "config key 'slam.association': unknown"
    assert str(ConfigError("--runs", "must be >= 1")) == "option '--runs': must be >= 1"
