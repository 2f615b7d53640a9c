import concurrent.futures
import math
import multiprocessing
import os.path
import re
import sys

import numpy as np
import pytest

from lmslam.association import METHODS, method, nearest_neighbour, register
from lmslam.config import replace
from lmslam.errors import ConfigError
from lmslam.plugins import is_spec, load, short_name
from lmslam.policy import make_policy
from lmslam.policy.baselines import EquidistantPolicy
from lmslam.sim.episode import EpisodeConfig, run_episode
from lmslam.sim.interfaces import EpisodeInfo

from . import plugin_examples
from .sim.maps import manhattan

ENV = manhattan(rows=3, n_features=40, seed=1)
CONFIG = replace(EpisodeConfig(), **{"sim.battery.capacity_m": 30.0})
AT = r" \(at tests/plugin_examples\.py:\d+\)$"  # where in the plugin it raised


def test_load_resolves_module_and_dotted_attribute():
    assert load("math:sqrt", "k") is math.sqrt
    assert load("os:path.join", "k") is os.path.join
    assert is_spec("math:sqrt") and not is_spec("nn")
    assert short_name("os:path.join") == "join" and short_name("mypkg.policies:Far") == "Far"


@pytest.mark.parametrize(
    "spec, why",
    [
        ("math", "not an import spec"),
        (":sqrt", "not an import spec"),
        ("lmslam_no_such_module:f", "cannot import 'lmslam_no_such_module' \\(ModuleNotFoundError"),
        ("math:no_such_function", "module 'math' has no attribute 'no_such_function'"),
    ],
)
def test_load_names_the_key_when_the_spec_does_not_import(spec, why):
    with pytest.raises(ConfigError, match=f"config key 'policy': .*{why}"):
        load(spec, "policy")


def test_a_spec_names_a_package_in_the_current_folder(tmp_path, monkeypatch):
    """As with ``python -m``, though the ``lmslam`` command does not put that folder on the path itself."""
    (tmp_path / "herepkg").mkdir()
    (tmp_path / "herepkg" / "__init__.py").write_text("VALUE = 42\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    assert load("herepkg:VALUE", "policy") == 42
    assert sys.path[-1] == str(tmp_path)


def test_make_policy_by_import_spec():
    policy = make_policy("tests.plugin_examples:DropAtStart")
    assert isinstance(policy, plugin_examples.DropAtStart)
    with pytest.raises(ConfigError, match="not callable"):
        make_policy("tests.plugin_examples:not_callable")
    with pytest.raises(ConfigError, match="policy 'builtins:dict' is not a policy: .* has no name and"):
        make_policy("builtins:dict")  # a callable, but what it makes is no policy
    with pytest.raises(ConfigError, match="policy 'tests.plugin_examples:makes_a_dict' made a builtins:dict, "
                                          "which is not a policy"):  # a factory: what it made, too
        make_policy("tests.plugin_examples:makes_a_dict")
    with pytest.raises(ConfigError, match="unknown policy 'nope'.*package.module:attribute"):
        make_policy("nope")


def test_a_policy_factory_that_raises_is_one_error_naming_it(capsys):
    with pytest.raises(ConfigError, match=r"config key 'policy': policy 'tests.plugin_examples:broken_fa"
                                          r"ctory' raised RuntimeError: boom" + AT):
        make_policy("tests.plugin_examples:broken_factory")
    from lmslam.cli import main

    assert main(["simulate", "manhattan", "--runs", "1", "--quiet",
                 "--policy", "tests.plugin_examples:broken_factory"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert "broken_factory' raised RuntimeError: boom" in err and "\n" not in err


def test_user_code_turns_a_plugins_exception_into_one_error_and_lets_the_toolkits_pass():
    from lmslam.errors import DataFormatError
    from lmslam.plugins import brief, is_user_code, user_code

    with pytest.raises(ConfigError, match=r"'k': f raised KeyError: 'x'$"):
        with user_code("k", "f", plugin_examples.counting_nn):
            raise KeyError("x")
    with pytest.raises(KeyError):  # a bug of the toolkit's own keeps its traceback
        with user_code("k", "f", nearest_neighbour):
            raise KeyError("x")
    with pytest.raises(DataFormatError):
        with user_code("k", "f", plugin_examples.counting_nn):
            raise DataFormatError("p", 1, "x")
    assert is_user_code(plugin_examples.DropAtStart()) and not is_user_code(make_policy("never"))
    from lmslam.plugins import guarded

    assert guarded(nearest_neighbour, "k", "f") is nearest_neighbour  # the toolkit's own: called bare
    with pytest.raises(ConfigError, match=r"'k': f raised ValueError: bad shapes" + AT):
        guarded(plugin_examples.raises_value_error, "k", "f")(None, None, None, None)
    assert brief(np.zeros(99, dtype=np.int64)) == "[0 0 0 0 0 0 ...] (shape (99,), int64)"
    assert brief(np.arange(2)) == "[0 1] (shape (2,), int64)" and brief("no") == "'no'"
    assert len(brief(list(range(100)))) == 60


def test_association_method_by_name_or_import_spec():
    assert method("gt") is None
    assert method("nn") is nearest_neighbour
    assert method("tests.plugin_examples:counting_nn") is plugin_examples.counting_nn
    with pytest.raises(ConfigError, match="config key 'slam.association': .*not callable"):
        method("tests.plugin_examples:not_callable", "slam.association")
    with pytest.raises(ConfigError, match="unknown method 'bogus' \\(known: gt, nn, jcbb"):
        method("bogus")
    with pytest.raises(ConfigError, match=r"two_arguments' cannot be called as method\(z, z_hat, C, R, conf"):
        method("tests.plugin_examples:two_arguments", "slam.association")
    with pytest.raises(ValueError, match="fn must take"):
        register("two", plugin_examples.two_arguments)
    from lmslam.slam import SlamConfig

    with pytest.raises(ConfigError, match="unknown method 'nope'"):
        SlamConfig(association="nope")  # when the config is made, not when an episode starts
    assert SlamConfig(association="not.imported.yet:fn").association == "not.imported.yet:fn"


def test_an_association_method_that_answers_wrongly_is_one_error_naming_it():
    config = replace(CONFIG, **{"slam.association": "tests.plugin_examples:pairs_all_with_the_first"})
    with pytest.raises(ConfigError, match=r"'tests.plugin_examples:pairs_all_with_the_first' must return \d+ "
                                          r"integers in -1\.\.\d+ .* none twice; got \[0 0"):
        run_episode(ENV, make_policy("never"), config, 0)
    config = replace(CONFIG, **{"slam.association": "tests.plugin_examples:unfinished"})
    with pytest.raises(ConfigError, match="plugin_examples:unfinished' raised NotImplementedError: TODO"):
        run_episode(ENV, make_policy("never"), config, 0)  # the caller's error, not a failed episode
    for name in ("gt", "mine:nn"):
        with pytest.raises(ValueError, match="other than 'gt'"):
            register(name, nearest_neighbour)


@pytest.mark.parametrize(("association", "why"), [
    ("many_answers", r"none twice; got \[0 0 0 0 0 0 \.\.\.\] \(shape \(99,\), int64\)$"),
    ("raises_value_error", r"'tests.plugin_examples:raises_value_error' raised ValueError: bad shapes" + AT),
])  # fmt: skip
def test_an_association_methods_error_is_one_short_line(association, why):
    config = replace(CONFIG, **{"slam.association": f"tests.plugin_examples:{association}"})
    with pytest.raises(ConfigError, match=f"config key 'association': .*{why}") as err:
        run_episode(ENV, make_policy("never"), config, 0)
    assert "\n" not in str(err.value)


def test_a_broken_estimate_met_in_a_method_of_ones_own_is_a_failed_episode_as_in_the_built_in_ones():
    config = replace(CONFIG, **{"slam.association": "tests.plugin_examples:breaks_down"})
    result = run_episode(ENV, make_policy("never"), config, 0)
    assert result.failed and result.reason.startswith("SlamFailure: front end at pose ")
    where = "method 'tests.plugin_examples:breaks_down' raised NotACovariance"  # and where it met it:
    at = "(at tests/plugin_examples.py:84)"
    assert result.reason.endswith(f": {where}: C must be positive semi-definite {at}")


@pytest.mark.parametrize(("policy", "why"), [
    ("RaisesInReset", "reset\\(\\) raised KeyError: 'boom'"),
    ("RaisesInAct", "act\\(\\) raised ZeroDivisionError: integer division or modulo by zero"),
])  # fmt: skip
def test_a_policy_that_raises_is_one_error_naming_it_in_this_process_and_in_the_pool(
    policy, why, capsys, monkeypatch
):
    """The user's bug, as an association method's is: not a failed episode, and no traceback, unless
    $LMSLAM_TRACEBACK asks for one: then it shows the plugin's line, from a worker process too."""
    spec = f"tests.plugin_examples:{policy}"
    with pytest.raises(ConfigError, match=f"config key 'policy': policy {spec} {why}{AT}"):
        run_episode(ENV, make_policy(spec), CONFIG, 0)
    from lmslam.cli import main

    for workers in ("1", "2"):
        args = ["simulate", "manhattan", "--runs", "2", "--quiet", "--workers", workers, "--policy", spec]
        assert main([*args, "--set", "sim.battery.capacity_m=20"]) == 2
        err = capsys.readouterr().err.strip()
        assert f"policy {spec} " in err and ("boom" in err or "zero" in err)
        assert "\n" not in err and "Traceback" not in err
        monkeypatch.setenv("LMSLAM_TRACEBACK", "1")
        assert main([*args, "--set", "sim.battery.capacity_m=20"]) == 2
        *trace, last = capsys.readouterr().err.strip().splitlines()
        assert last == err and "Traceback (most recent call last):" in trace
        line = 60 if policy == "RaisesInReset" else 67
        assert f'tests/plugin_examples.py", line {line}, in ' in "\n".join(trace)
        monkeypatch.delenv("LMSLAM_TRACEBACK")


@pytest.mark.parametrize("seed", [-1, 1.0, "1", True])
def test_an_episode_seed_that_is_no_integer_from_0_up_is_one_error(seed):
    with pytest.raises(ConfigError, match="'seed': an episode's seed must be an integer >= 0"):
        run_episode(ENV, make_policy("never"), CONFIG, seed)


def _episode(association: str, seed: int) -> tuple[float, int, np.ndarray]:
    """An episode with ``association``; E, how often this process called counting_nn, and the estimate."""
    config = replace(CONFIG, **{"slam.association": association})
    r = run_episode(ENV, make_policy("tests.plugin_examples:DropAtStart"), config, seed)
    assert not r.failed, r.reason
    return r.E, plugin_examples.calls, r.est_path


def test_import_specs_work_in_fresh_worker_processes_where_registered_names_do_not():
    """What a forkserver pool (the learner's and the experiments') or a Dask worker sees: the spec resolves
    there and gives the run of the built-in method; a name registered in this process does not exist."""
    reference = _episode("nn", 4)
    register("counting-here", plugin_examples.counting_nn, replace=True)
    try:
        ctx = multiprocessing.get_context("forkserver")
        with concurrent.futures.ProcessPoolExecutor(1, mp_context=ctx) as pool:
            E, calls, path = pool.submit(_episode, "tests.plugin_examples:counting_nn", 4).result()
            with pytest.raises(ConfigError, match="unknown method 'counting-here'"):
                pool.submit(_episode, "counting-here", 4).result()
    finally:
        METHODS.pop("counting-here")
    assert calls > 0  # the user's function ran, in the worker
    assert E == reference[0] and np.array_equal(path, reference[2])


def test_an_experiment_evaluates_user_code_named_by_import_spec(tmp_path):
    """A researcher's policy and association method in an experiment's table, run on a two-worker pool."""
    import csv

    from experiments.common.experiment import main
    from experiments.marker_benefit import MarkerBenefit

    from .experiments.test_marker_benefit import TINY

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    mine, assoc = "tests.plugin_examples:DropAtStart", "tests.plugin_examples:counting_nn"
    argv = ["--config", str(cfg), "--out", str(tmp_path / "mb"), "--quiet", "--workers", "2",
            "--set", f"evaluation.approaches=['{mine}', 'never']",
            "--set", f"evaluation.associations=['{assoc}']", "--set", "consistency_runs=1",
            "--set", "headroom.runs=0"]  # fmt: skip
    assert main(MarkerBenefit, argv) == 0
    with (tmp_path / "mb" / "runs.csv").open() as fh:
        runs = list(csv.DictReader(fh))
    assert {r["approach"] for r in runs} == {mine, "never"} and {r["association"] for r in runs} == {assoc}
    assert all(r["failed"] == "0" for r in runs)
    assert {int(r["markers_dropped"]) for r in runs if r["approach"] == mine} == {5}  # drops them all at once
    table = (tmp_path / "mb" / "table.md").read_text()
    assert "| DropAtStart |" in table and "counting_nn" in table and mine not in table  # short names


def test_an_experiment_names_the_key_of_a_spec_that_does_not_import(tmp_path, capsys):
    from experiments.common.experiment import main
    from experiments.marker_benefit import MarkerBenefit

    for key, value in (("approaches", "['mypkg_missing:Policy', 'never']"), ("associations", "['nope']")):
        assert main(MarkerBenefit, ["--out", str(tmp_path), "--set", f"evaluation.{key}={value}"]) == 2
        err = capsys.readouterr().err
        assert f"evaluation.{key}" in err and "Traceback" not in err


def test_what_an_association_leaves_unpaired_shows_in_the_observations_used():
    config = replace(CONFIG, **{"slam.association": "tests.plugin_examples:pairs_nothing"})
    nothing = run_episode(ENV, make_policy("never"), config, 1)
    nn = run_episode(ENV, make_policy("never"), CONFIG, 1)
    assert nothing.observations == nn.observations
    assert nothing.observations_used < nn.observations_used <= nn.observations


class SaysNo:
    """A policy with a bug: it answers in words."""

    name = "says-no"

    def reset(self, info, rng):
        pass

    def act(self, state, rng):
        return "no"


def test_a_policy_must_answer_true_or_false_and_have_the_protocol():
    why = r"policy tests\.test_plugins:SaysNo: act\(\) must return True \(drop\) or False \(keep\), got 'no'"
    with pytest.raises(ConfigError, match=why):  # by its class: its name may be any
        run_episode(ENV, SaysNo(), CONFIG, 0)
    with pytest.raises(ConfigError, match=r"'policy': builtins:object is not a policy: it needs a name and "
                                          r"the methods reset\(info, rng\) and act\(state, rng\), and has no "
                                          r"name and reset and act$"):  # fmt: skip
        run_episode(ENV, object(), CONFIG, 0)  # type: ignore[arg-type]
    why = r"^config key 'policy': policy 'tests\.plugin_examples:NoReset' is not a policy: .* has no reset$"
    with pytest.raises(ConfigError, match=why):  # its spec once, and what it lacks
        make_policy("tests.plugin_examples:NoReset")


def test_only_the_lmslam_package_itself_is_the_toolkit():
    from lmslam.plugins import is_user_code

    def made_in(module):
        return type("Thing", (), {"__module__": module})()

    assert not is_user_code(made_in("lmslam")) and not is_user_code(made_in("lmslam.policy.baselines"))
    assert is_user_code(made_in("lmslam_contrib.policies")) and is_user_code(made_in("mylmslam"))


class FailingSchedule(EquidistantPolicy):
    """A user's policy on the toolkit's reset: the schedule it plugs in has a bug."""

    def _schedule(self, info, rng):
        raise KeyError("boom")


def test_a_plugin_calling_through_toolkit_code_is_still_the_plugins_error():
    from lmslam.plugins import guarded

    policy = FailingSchedule()  # its reset is lmslam's, the code that fails is the user's
    reset = guarded(policy.reset, "policy", "policy mine reset()", policy)
    with pytest.raises(ConfigError, match=r"'policy': policy mine reset\(\) raised KeyError: 'boom' \(at "
                                          r"tests/test_plugins\.py:\d+\)$"):
        reset(EpisodeInfo(markers=2, expected_decisions=10), np.random.default_rng(0))


def test_a_spec_adds_no_folder_when_the_current_one_is_on_the_path(tmp_path, monkeypatch):
    (tmp_path / "herepkg2").mkdir()
    (tmp_path / "herepkg2" / "__init__.py").write_text("VALUE = 7\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", ["", *(p for p in sys.path if p not in ("", str(tmp_path)))])
    before = list(sys.path)
    assert load("herepkg2:VALUE", "policy") == 7
    assert sys.path == before


def test_brief_keeps_what_fits_and_puts_a_long_repr_on_one_line():
    from lmslam.plugins import brief

    assert brief(np.arange(6)) == "[0 1 2 3 4 5] (shape (6,), int64)"  # all six shown: no "..."
    assert brief(np.arange(7)) == "[0 1 2 3 4 5 ...] (shape (7,), int64)"
    assert brief("x" * 58) == "'" + "x" * 58 + "'"  # 60 characters: kept whole
    assert brief("x" * 59) == "'" + "x" * 56 + "..."

    class Lines:
        def __repr__(self):
            return "Lines(\n    a=1,\n    b=2)"

    assert brief(Lines()) == "Lines( a=1, b=2)"


def test_a_plugins_error_names_the_line_of_the_plugin_it_was_raised_at(tmp_path, monkeypatch):
    """The deepest line of the plugin's own module, though it raised deeper, in numpy; its path as given
    from the current folder, else in full."""
    from lmslam.plugins import user_code

    module = tmp_path / "deep_plugin.py"
    module.write_text("import numpy as np\n\n\ndef method(z):\n    return np.linalg.inv(z)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    fn = load("deep_plugin:method", "k")
    with pytest.raises(ConfigError, match=f"raised LinAlgError: Singular matrix \\(at {module}:5\\)$"):
        with user_code("k", "f", fn):
            fn(np.zeros((2, 2)))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match=r"Singular matrix \(at deep_plugin\.py:5\)$"):
        with user_code("k", "f", fn):
            fn(np.zeros((2, 2)))


def test_an_edit_of_a_plugins_file_changes_the_fingerprints_of_its_runs(tmp_path, monkeypatch):
    """Else a rerun after the edit reuses the old code's runs; and two classes sharing a name are two."""
    from lmslam.plugins import code_digests
    from lmslam.policy import policy_identity
    from lmslam.results import fingerprint

    def fingerprints():
        return fingerprint({"association": "editedpkg:nn"}), fingerprint(policy_identity(make_policy(early)))

    monkeypatch.syspath_prepend(str(tmp_path))
    source, early = tmp_path / "editedpkg.py", "editedpkg:Early"
    body = ("from tests.plugin_examples import DropAtStart\n"
            "class Early(DropAtStart):\n    pass\n"
            "def nn(z, z_hat, C, R, confidence=0.95):\n    return [-1] * len(z)\n")  # fmt: skip
    source.write_text(body)
    before = fingerprints()
    same_name = policy_identity(make_policy("tests.plugin_examples:DropAtStart"))
    assert same_name["policy"] == policy_identity(make_policy(early))["policy"]  # only the class tells them
    assert same_name != policy_identity(make_policy(early))
    source.write_text(body + "# tuned\n")
    after = fingerprints()
    assert before[0] != after[0] and before[1] != after[1]
    assert after == fingerprints()  # stable while the file is
    toolkit = ["never", "nn", "lmslam.policy.place:PlacePolicy", "no_such_pkg:x", "C:/maps"]
    assert code_digests({"a": toolkit}) == {}  # the toolkit's own, and text that is no spec: as before
    assert policy_identity(make_policy("equidistant")).keys() == {"name", "params"}


def test_an_unknown_name_in_a_worker_process_says_that_registered_names_stay_where_they_were_registered():
    from lmslam.learn.executors import make_executor

    register("registered_here", nearest_neighbour)
    try:
        assert method("registered_here") is nearest_neighbour
        with pytest.raises(ConfigError, match=r"unknown method 'nope' \(known: .*:function\)$"):
            method("nope")  # here: no hint
        why = r"unknown method 'registered_here' .*; in a worker process, .*instead of register\(\)$"
        with make_executor(2) as pool, pytest.raises(ConfigError, match=why):
            pool.submit(method, "registered_here").result()
    finally:
        METHODS.pop("registered_here")


def test_a_module_that_fails_as_it_imports_is_named_with_the_line_it_failed_at(tmp_path, monkeypatch):
    (tmp_path / "failingpkg.py").write_text("import math\nimport numpyy  # a typo\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    at = re.escape(f" (at {tmp_path / 'failingpkg.py'}:2)")
    with pytest.raises(ConfigError, match=r"^config key 'policy': cannot import 'failingpkg' \(ModuleNotFound"
                       rf"Error: No module named 'numpyy'\){at}$"):  # fmt: skip
        load("failingpkg:X", "policy")
    with pytest.raises(ConfigError, match=r"No module named 'failingpkgg'\)$"):  # a misspelt spec: no line
        load("failingpkgg:X", "policy")
