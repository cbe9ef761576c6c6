"""The entry-point lines the lead adds to pyproject ([project.entry-points."sonify.encoders"]) resolve.

Until they are merged the registry cannot see them, so this loads the same lines by hand.
"""

from importlib.metadata import EntryPoint

import pytest

from sonify.encoders.base import Encoder

LINES = {
    "varde-belt": "encoders.varde_belt:VardeBeltEncoder",
    "ring-belt": "encoders.ring_belt:RingBeltEncoder",
    "lechal": "encoders.lechal:LeChalEncoder",
}


@pytest.mark.parametrize("name,value", sorted(LINES.items()))
def test_entry_point_line_loads_an_encoder_of_that_name(name, value):
    cls = EntryPoint(name=name, value=value, group="sonify.encoders").load()
    assert issubclass(cls, Encoder) and cls.name == name and cls.description
    enc = cls()
    assert isinstance(enc.new_state(), dict)
