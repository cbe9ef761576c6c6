import pytest

from sonify.encoders.base import Encoder
from sonify.encoders.registry import available, get
from sonify.errors import ParameterError


def test_builtins_are_registered_through_entry_points():
    encs = available()
    assert "tonal" in encs
    for name, cls in encs.items():
        assert issubclass(cls, Encoder) and cls.description and "\n" not in cls.description


def test_unknown_encoder_lists_the_choices():
    with pytest.raises(ParameterError, match="registered encoders: .*tonal"):
        get("nope")
