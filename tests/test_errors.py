import pickle
import signal
import threading

import pytest

from lmslam.errors import (
    ConfigError,
    DataFormatError,
    MissingDataError,
    Terminated,
    interrupted,
    sigterm_as_interrupt,
)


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


def test_a_data_format_error_names_the_file_and_the_line_when_there_is_one():
    assert str(DataFormatError("a.g2o", 7, "bad")) == "a.g2o:7: bad"
    assert str(DataFormatError("m.yaml", None, "no image")) == "m.yaml: no image"


def test_a_short_option_is_an_option_too():
    assert str(ConfigError("-j", "must be >= 1")) == "option '-j': must be >= 1"


def test_a_missing_data_error_is_caught_as_a_missing_file():
    assert isinstance(MissingDataError("maps/x.yaml not found"), FileNotFoundError)


class Stray(Exception):
    """Raised by the SIGTERM handler in place before the block."""


def test_sigterm_in_the_block_raises_terminated_and_the_old_handler_comes_back():
    def stray(signum, frame):
        raise Stray()

    before = signal.signal(signal.SIGTERM, stray)
    try:
        with pytest.raises(Terminated), sigterm_as_interrupt():
            signal.raise_signal(signal.SIGTERM)
        assert signal.getsignal(signal.SIGTERM) is stray
    finally:
        signal.signal(signal.SIGTERM, before)


def test_outside_the_main_thread_the_block_changes_nothing():
    failed: list[BaseException] = []

    def work() -> None:
        try:
            with sigterm_as_interrupt():
                pass
        except BaseException as exc:  # noqa: BLE001 - what the thread raised is the test's result
            failed.append(exc)

    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    assert failed == []


def test_an_interrupt_says_what_it_was_and_exits_with_128_plus_the_signal():
    assert interrupted(Terminated()) == ("terminated", 143)
    assert interrupted(KeyboardInterrupt()) == ("interrupted", 130)
