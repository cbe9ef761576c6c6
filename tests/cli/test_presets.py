"""`sonify presets`: the actions, the unit read from each key's name, and the key lines of
`presets show` (type, unit, range, doc) for every table including [frontend] and [belt]."""

from dataclasses import dataclass

import pytest

from sonify.cli.main import build_parser
from sonify.cli.presets import key_lines, sections, unit_of
from sonify.cli._common import resolve_preset
from sonify.params import param


@pytest.mark.parametrize("name, unit", [
    ("min_range_m", "metres"), ("kick_ms", "milliseconds"), ("alert_repeat_s", "seconds"),
    ("limiter_release_db_s", "dB per second"), ("ceiling_dbfs", "dBFS"), ("level_far_db", "dB"),
    ("pwm_hz", "Hz"), ("frequencies_hz", "Hz"), ("pitch_deg", "degrees"), ("ground_noise_px", "pixels"),
    ("square_mm", "millimetres"), ("velocity_mps", "metres per second"),
    ("sample_rate", "Hz"), ("match_width", "pixels"), ("uniqueness_ratio", "percent"),
    ("texture_threshold", "grey levels"),
    ("rows", None), ("motors", None), ("kick_duty", None), ("statistic", None), ("seed", None),
    ("ramps", None), ("items", None),  # ends in "s"/"ms" letters but not in a unit suffix
])
def test_unit_of(name, unit):
    assert unit_of(name) == unit


@dataclass(frozen=True)
class Toy:
    gap_m: float = param(0.5, gt=0.0, max=3.0, doc="how far apart")
    count: int = param(2, min=1)
    mode: str = param("a", choices=("a", "b"))
    on: bool = param(True)
    steps_ms: tuple[float, ...] = param((1.0, 2.0), min=0.0)


def test_key_lines_type_unit_range_doc():
    assert key_lines(Toy(gap_m=1.25)) == [
        "  gap_m = 1.25  (a number in metres; > 0.0 and <= 3.0; how far apart)",
        "  count = 2  (an integer; >= 1)",
        "  mode = 'a'  (a string; one of 'a', 'b')",
        "  on = true  (true/false)",
        "  steps_ms = [1.0, 2.0]  (a list of numbers in milliseconds; >= 0.0)",
    ]


def test_sections_in_data_flow_order_with_the_presets_values():
    r = resolve_preset("varde-belt", ["frontend.min_range_m=0.8", "belt.pwm_hz=150"])
    names = [name for name, _ in sections(r)]
    assert names == ["grid", "camera", "frontend", "encoder", "audio", "belt"]
    tables = dict(sections(r))
    assert tables["frontend"].min_range_m == 0.8 and tables["belt"].pwm_hz == 150.0
    assert tables["belt"].kick_ms == 20.0  # from the preset file
    assert type(tables["frontend"]).__name__ == "FrontEndParams"


def test_parser():
    assert build_parser().parse_args(["presets"]).action == "list"
    a = build_parser().parse_args(["presets", "show", "lechal"])
    assert (a.action, a.name) == ("show", "lechal")


def test_bad_action_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["presets", "delete"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "invalid choice: 'delete'" in err


@pytest.mark.parametrize("action, what", [("show", "name"), ("check", "file")])
def test_show_and_check_need_a_name(run_cli, action, what):
    assert run_cli("presets", action) == (2, "", f"sonify: error: sonify presets {action} needs a preset {what}\n")


def test_unknown_preset(run_cli):
    code, out, err = run_cli("presets", "show", "no-such-preset")
    assert code == 2 and out == "" and len(err.splitlines()) == 1 and "no-such-preset" in err


def test_list_and_check(run_cli):
    code, out, _ = run_cli("presets", "list")
    names = [line.split(":")[0] for line in out.splitlines()]
    assert code == 0 and {"visual-system", "default", "varde-belt", "ring-belt", "lechal"} <= set(names)
    assert all(line.endswith(")") and "(encoder " in line for line in out.splitlines())
    assert run_cli("presets", "check", "presets/lechal.toml") == (0, "ok: presets/lechal.toml (preset lechal, encoder lechal)\n", "")
