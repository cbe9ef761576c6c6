import subprocess
import sys
import types

import pytest

from sonify.encoders import registry
from sonify.encoders.base import Encoder
from sonify.encoders.registry import available, get, origin
from sonify.encoders.tonal import TonalEncoder
from sonify.errors import ParameterError


def test_builtins_are_registered_through_entry_points():
    encs = available()
    assert "tonal" in encs
    for name, cls in encs.items():
        assert issubclass(cls, Encoder) and cls.description and "\n" not in cls.description


def test_unknown_encoder_lists_the_choices():
    with pytest.raises(ParameterError, match="registered encoders: .*tonal"):
        get("nope")


def test_the_origin_names_the_distribution_and_its_version():
    import sonify

    o = origin("tonal")
    assert (o.distribution, o.version) == ("sonify", sonify.__version__)


class FakeEP:
    """An entry point as importlib.metadata gives it: name, value, the distribution, load()."""

    def __init__(self, name, target, dist="sonify", version="0.1.0"):
        self.name, self.value = name, f"{dist}_mod:{name}"
        self.dist = types.SimpleNamespace(name=dist, version=version)
        self._target = target

    def load(self):
        if isinstance(self._target, BaseException):
            raise self._target
        return self._target


class Good(TonalEncoder):
    pass


@pytest.fixture
def fake(monkeypatch):
    """Install a list of fake entry points; the warnings of earlier tests are forgotten."""
    monkeypatch.setattr(registry, "_warned", set())

    def install(*eps):
        monkeypatch.setattr(registry, "entry_points", lambda group: list(eps) if group == registry.GROUP else [])
    return install


def test_a_plugin_that_fails_to_import_is_skipped_with_one_line_naming_its_distribution(fake, capsys):
    fake(FakeEP("tonal", TonalEncoder), FakeEP("good", Good, "good-plugin", "1.0"),
         FakeEP("bad", ImportError("No module named 'numpyy'"), "broken-plugin", "0.3"))
    encs = available()
    assert encs == {"tonal": TonalEncoder, "good": Good}
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "broken-plugin 0.3" in err[0] and "'bad'" in err[0] and "numpyy" in err[0], err
    available()                                              # one line per process, not per call
    assert capsys.readouterr().err == ""
    assert get("tonal") is TonalEncoder and get("good") is Good
    with pytest.raises(ParameterError) as e:
        get("bad")
    msg = str(e.value)
    assert "'bad'" in msg and "broken-plugin 0.3" in msg and "ImportError" in msg and "\n" not in msg


def test_a_plugin_that_is_not_an_encoder_is_skipped(fake, capsys):
    fake(FakeEP("tonal", TonalEncoder), FakeEP("notenc", dict, "odd-plugin", "2.0"),
         FakeEP("func", lambda: None, "odd-plugin", "2.0"))
    assert available() == {"tonal": TonalEncoder}
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("odd-plugin 2.0" in line and "not a sonify.encoders.Encoder" in line for line in err)
    with pytest.raises(ParameterError, match="'notenc'.*odd-plugin 2.0"):
        get("notenc")


def test_a_plugin_claiming_a_builtin_name_is_skipped_and_the_builtin_kept(fake, capsys):
    fake(FakeEP("tonal", Good, "squatter", "0.1"), FakeEP("tonal", TonalEncoder))
    assert get("tonal") is TonalEncoder
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "squatter 0.1" in err[0] and "built-in" in err[0], err
    assert available() == {"tonal": TonalEncoder}
    assert origin("tonal").distribution == "sonify"


def test_two_plugins_claiming_one_name_are_both_skipped(fake, capsys):
    fake(FakeEP("tonal", TonalEncoder), FakeEP("twin", Good, "twin-a", "1"), FakeEP("twin", Good, "twin-b", "2"))
    assert available() == {"tonal": TonalEncoder}
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "twin-a 1" in err[0] and "twin-b 2" in err[0], err
    with pytest.raises(ParameterError, match="'twin'.*twin-a 1.*twin-b 2"):
        get("twin")


def test_get_loads_only_the_entry_points_of_the_name_asked(fake, capsys):
    fake(FakeEP("tonal", TonalEncoder), FakeEP("bad", ImportError("boom"), "broken-plugin", "0.3"))
    assert get("tonal") is TonalEncoder
    assert capsys.readouterr().err == ""                    # the broken plug-in was never imported


def test_the_encoders_command_survives_a_broken_plugin(fake, capsys):
    from sonify.cli.main import main

    fake(FakeEP("tonal", TonalEncoder), FakeEP("bad", RuntimeError("plug-in bug"), "broken-plugin", "0.3"))
    assert main(["encoders"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("tonal: ") and "bad" not in out
    assert err.count("\n") == 1 and "broken-plugin 0.3" in err and "plug-in bug" in err
