"""``sonify trials check`` refuses what ``sonify stimuli`` would refuse after rendering: a level
over the ceiling, a condition beyond the preset's range (digital silence); the same row, the
same words, levels to 0.01 dB."""

import json
import re

HEAD = "trial_id,preset,azimuth_deg,elevation_deg,distance_m"


def write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def refusal(err):
    """The row's line of a one-line error, without the leading 'sonify: error: '."""
    line = err.strip().splitlines()[-1]
    return re.sub(r"^sonify: error: (\d+ of \d+ trials failed[^;]*; first: )?", "", line)


def test_a_table_stimuli_refuses_for_the_ceiling_is_refused_by_check_with_the_same_row(tmp_path, run_cli):
    cal = write(tmp_path, json.dumps({"db_spl_at_0dbfs": {"left": 100, "right": 100}}), "cal.json")
    table = write(tmp_path, HEAD + ",level_spl\na,visual-system,1,0,1,65\nb,visual-system,1,0,0.3,92\n")
    code, out, check_err = run_cli("trials", "check", table, "--calibration", cal)
    assert code == 2 and check_err.count("\n") == 1 and "Traceback" not in check_err
    code, out, stim_err = run_cli("stimuli", table, "-o", tmp_path / "out", "--calibration", cal, "--progress", "none")
    assert code == 2
    assert refusal(check_err) == refusal(stim_err)
    m = re.search(r"row 2 \(trial b\): the rendered stimulus reaches LAFmax (\d+\.\d\d) dB\(A\) in the right ear, "
                  r"over the ceiling 80\.00 dB\(A\)", check_err)
    assert m and 82.8 < float(m.group(1)) < 83.0, check_err
    side = json.loads((tmp_path / "out" / "a.json").read_text())  # a was written; its level is to 0.01 dB too
    assert side["levels"]["lafmax_right_db"] == round(side["levels"]["lafmax_right_db"], 2)
    # just over a ceiling: 0.01 dB is visible, not rounded away to the ceiling itself
    ceiling = f"{float(m.group(1)) - 0.01:.2f}"
    code, out, err = run_cli("trials", "check", table, "--calibration", cal, "--ceiling-spl", ceiling)
    assert code == 2 and f"LAFmax {m.group(1)} dB(A)" in err and f"over the ceiling {ceiling} dB(A)" in err
    code, out, err = run_cli("trials", "check", table, "--calibration", cal, "--ceiling-spl", "85")
    assert code == 0 and out.startswith("ok:")


def test_a_1_to_6_m_design_on_visual_system_is_refused_naming_the_6_m_rows(tmp_path, run_cli):
    rows = "".join(f"d{d}a{a},visual-system,{a},0,{d}\n" for d in range(1, 7) for a in (-10, 10))
    table = write(tmp_path, HEAD + "\n" + rows)
    code, out, err = run_cli("trials", "check", table)
    assert code == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[-1] == f"sonify: error: {table}: 2 bad rows of 12"
    assert [re.search(r"row (\d+) \(trial ([\w-]+)\)", x).groups() for x in lines[:-1]] == [("11", "d6a-10"), ("12", "d6a10")]
    assert all("digital silence" in x and "expect_silence = true" in x for x in lines[:-1])
    assert not (tmp_path / "out").exists()
    quiet = write(tmp_path, HEAD + ",expect_silence\n" + rows.replace(",6\n", ",6,true\n").replace(
        "\n", ",false\n").replace("true,false", "true"), "q.csv")
    code, out, err = run_cli("trials", "check", quiet)
    assert code == 0 and out.strip() == f"ok: {quiet} (12 trials)", err
