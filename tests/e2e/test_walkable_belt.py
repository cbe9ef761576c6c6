"""The belt on the walkable-space model, measured on `sonify render ... --belt OUT.csv` (duties read
in the middle of every frame) and the sidecar's events, against what a careful guide would do,
computed from each scene's geometry (tests/e2e/walktools.py)."""

from __future__ import annotations

import math

import pytest

from e2e.walktools import (BODY_M, away_from, box, camera, corridor_blocked, door, mid_frames, pole, render, side_of,
                           wall, write)

POLE_X = -2.0 * math.tan(math.radians(9.0))  # 9 degrees left of centre at 2 m


def sides(sched, duration):
    return [side_of(sched.duty_at(t)) for t in mid_frames(duration)]


def switches(seq):
    return sum(1 for a, b in zip(seq, seq[1:]) if a != b)


def test_a_static_pole_left_of_the_path_sends_the_walker_right_without_a_switch(tmp_path, run_cli):
    assert corridor_blocked(POLE_X - 0.04, POLE_X + 0.04)  # the pole stands in the body's corridor
    scene = write(tmp_path, "pole", camera(5.0) + pole(POLE_X, 2.0))
    sched, events, _ = render(run_cli, tmp_path, scene, "varde-belt")
    got = sides(sched, 5.0)
    assert switches(got) == 0 and set(got) == {away_from(POLE_X)}
    assert sched.duty_at(2.5).tolist() == [0, 0, 0.75, 0.75]  # 2 m: the 1.7-3.7 m band
    assert "no_free_path" not in {e["name"] for e in events}


def test_walking_toward_the_pole_never_chooses_its_side(tmp_path, run_cli):
    scene = write(tmp_path, "walk", camera(3.0) + pole(POLE_X, 4.0, speed=1.0))
    sched, _, _ = render(run_cli, tmp_path, scene, "varde-belt")
    got = sides(sched, 3.0)
    pole_side = "left" if POLE_X < 0 else "right"
    assert got.count(pole_side) == 0 and got.count("all") == 0
    assert got.count(away_from(POLE_X)) == len(got)  # blocked the whole way, passed on the free side


def test_a_passable_wall_ahead_is_steered_round_not_no_free_path(tmp_path, run_cli):
    # 0.9 m wide, 1.5 m ahead, open ground both sides: a careful guide veers round it
    scene = write(tmp_path, "w09", camera(1.0) + box(0.0, 1.5, 0.9, 2.0, length=0.05))
    sched, events, _ = render(run_cli, tmp_path, scene, "varde-belt")
    got = sides(sched, 1.0)
    assert set(got) in ({"left"}, {"right"}) and "no_free_path" not in {e["name"] for e in events}
    assert max(sched.duty_at(0.5)) == 1.0  # 1.5 m <= 1.7 m


def test_left_open_centre_and_right_blocked_drives_the_left_motors_full(tmp_path, run_cli):
    scene = write(tmp_path, "lo", camera(1.0) + wall(-0.3, 4.0, 1.2))
    sched, events, _ = render(run_cli, tmp_path, scene, "varde-belt")
    assert all(sched.duty_at(t).tolist() == [1, 1, 0, 0] for t in mid_frames(1.0)[2:])
    assert "no_free_path" not in {e["name"] for e in events}


def test_a_wall_across_every_path_is_no_free_path(tmp_path, run_cli):
    scene = write(tmp_path, "aw", camera(1.0) + wall(-4.0, 4.0, 2.0))
    sched, events, _ = render(run_cli, tmp_path, scene, "varde-belt")
    assert sched.duty_at(0.5).tolist() == [1, 1, 1, 1] and "no_free_path" in {e["name"] for e in events}


def test_the_no_free_path_distance_is_the_presets(tmp_path, run_cli):
    # just inside and just outside 2.6 m (the wall's near face; thickness 0.05 m)
    for y, nfp in ((2.45, True), (2.85, False)):
        scene = write(tmp_path, f"nfp{y}", camera(0.6) + wall(-4.0, 4.0, y))
        _, events, _ = render(run_cli, tmp_path, scene, "varde-belt")
        assert ("no_free_path" in {e["name"] for e in events}) == nfp, y


def test_a_flashlight_modified_belt_facing_a_wall_is_no_free_path(tmp_path, run_cli):
    """Hidden cells are unknown to the model, never free: the cone shows nothing of the wall's
    sides, and the ground seen clear only to the wall's base blocks every heading there."""
    from sonify.presets import path as preset_path

    text = preset_path("varde-belt").read_text()
    text = text.replace('name = "varde-belt"', 'name = "varde-flashlight"', 1)
    text = text.replace("[encoder]", '[[modifier]]\nname = "flashlight"\nwidth_deg = 10.0\n\n[encoder]', 1)
    (tmp_path / "vf.toml").write_text(text)
    scene = write(tmp_path, "fw", camera(1.0) + wall(-4.0, 4.0, 2.0))
    sched, events, _ = render(run_cli, tmp_path, scene, str(tmp_path / "vf.toml"))
    assert sched.duty_at(0.5).tolist() == [1, 1, 1, 1] and "no_free_path" in {e["name"] for e in events}


def test_a_head_height_sign_warns_at_most_every_2_s_from_3_m_until_passed(tmp_path, run_cli):
    speed, start = 1.2, 4.0
    scene = write(tmp_path, "sign", camera(3.6) + box(0.0, start, 0.6, 0.2, length=0.05, base=1.6, speed=speed))
    _, events, _ = render(run_cli, tmp_path, scene, "varde-belt")
    at_3m, passed = (start - 3.0) / speed, (start - 0.025) / speed  # from the geometry: its near face
    warn = [e["t"] for e in events if e["name"] == "head_height"]
    assert warn and warn[0] <= at_3m + 0.2
    gaps = [b - a for a, b in zip([at_3m] + warn, warn + [passed])]
    assert max(gaps) <= 2.0 + 1e-6, warn  # also after it left the top of the view (about 1.6 m)


def test_a_gap_narrower_than_the_body_blocks_straight_ahead(tmp_path, run_cli):
    # a 0.5 m gap straight ahead at 2 m in a wall across the path: narrower than BODY_M
    assert 0.5 < BODY_M
    scene = write(tmp_path, "slot", camera(1.0) + door(0.0, 0.5, 2.0))
    sched, events, _ = render(run_cli, tmp_path, scene, "varde-belt")
    assert sched.duty_at(0.5).tolist() == [1, 1, 1, 1] and "no_free_path" in {e["name"] for e in events}


BELTS = ("varde-belt", "ring-belt", "lechal")


@pytest.mark.parametrize("preset", [*BELTS, "freespace", "nearest", "sound-of-vision", "visual-system", "default"])
def test_an_open_street_is_silent_and_still(tmp_path, run_cli, preset):
    import soundfile as sf

    scene = write(tmp_path, "open", camera(10.0))
    sched, events, side = render(run_cli, tmp_path, scene, preset, "--fps", "10", belt=preset in BELTS)
    assert events == [], f"{preset}: {events[:3]}"
    if sched is not None:
        assert all(d == 0 for _, _, d in sched.rows()), f"{preset}: a motor was driven"
    x, _ = sf.read(tmp_path / f"open-{preset}.wav")
    assert abs(x).max() == 0.0, f"{preset}: the WAV is not silent (peak {abs(x).max():.2e})"
