"""Headphone calibration files and the fast (125 ms) level meter."""

import numpy as np
import pytest

from sonify.errors import InputError
from sonify.experiments.levels import fast_max_dbfs, load_calibration

SR = 48000


@pytest.mark.parametrize("content, fragment", [
    ('{"db_spl_at_0dbfs": {"left": 100}}', "exactly the keys left and right"),
    ('{"db_spl_at_0dbfs": 300}', "within 40..160"),
    ('{"gain": 3, "db_spl_at_0dbfs": 100}', "unknown key 'gain'"),
    ('{"headphone": "x"}', "missing db_spl_at_0dbfs"),
    ("not json", "not valid JSON"),
])
def test_bad_calibration_files(tmp_path, content, fragment):
    p = tmp_path / "c.json"
    p.write_text(content)
    with pytest.raises(InputError, match=fragment):
        load_calibration(p)


def test_fast_level_of_a_sine_reads_its_peak_level():
    t = np.arange(SR) / SR
    x = 10 ** (-20 / 20) * np.sin(2 * np.pi * 1000 * t)
    assert fast_max_dbfs(x, SR) == pytest.approx(-20.0, abs=0.01)
    assert fast_max_dbfs(x, SR, "A") == pytest.approx(-20.0, abs=0.05)  # A-weighting is 0 dB at 1 kHz
    low = 10 ** (-20 / 20) * np.sin(2 * np.pi * 63 * t)
    assert fast_max_dbfs(low, SR, "A") == pytest.approx(-20 - 26.2, abs=0.1)  # IEC 61672: -26.2 dB at 63 Hz
