import pytest

from lmslam.config import read_toml
from lmslam.errors import DataFormatError, MissingDataError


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
