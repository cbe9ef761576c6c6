"""Per-object loudness: a pedestrian approaching 1 m inside a facade follows the distance law while
the facade stays put (measured on the rendered WAVs: the mix minus the same scene without the
person, 0.5 s windows centred where the geometry puts the person's face; measured 20.3 dB from
4.5 m to 1.1 m, the law 21.7 dB)."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from e2e.walktools import camera, write

SPEED, Y0 = 1.2, 5.0                      # the person's centre starts 5 m ahead (its face at 4.75 m)
FACADE = ('[[object]]\nkind = "wall"\nstart_m = [1.4, 0.3]\nend_m = [1.4, 12.0]\nheight_m = 3.0\n'
          'thickness_m = 0.2\n')
PERSON = f'[[object]]\nkind = "person"\nx_m = 0.3\ny_m = {Y0}\nvelocity_mps = [0.0, {-SPEED}]\n'


def windows_db(x, sr, win=0.5):
    n = int(win * sr)
    k = len(x) // n
    return 20 * np.log10(np.maximum(np.sqrt((x[: k * n].reshape(k, n, 2) ** 2).mean(axis=(1, 2))), 1e-12))


@pytest.mark.parametrize("preset", ["visual-system", "default"])
@pytest.mark.parametrize("wall_x, person_x", [(1.4, 0.3), (1.5, 0.4)])
def test_a_pedestrian_beside_a_facade_follows_its_own_law(tmp_path, run_cli, preset, wall_x, person_x):
    """0.85 m between the person and the facade (more than a body width): measured 20.3-22.1 dB
    from 4.5 to 1.1 m. With a facade at 1.5 m, segmentation by distance alone joined the person to
    the facade's far cells at about 4 m: a 2.9 dB fall between windows with `visual-system`."""
    duration = 3.6                         # the face from 4.75 m to 0.43 m
    facade = FACADE.replace("[1.4, ", f"[{wall_x}, ")
    person = PERSON.replace("x_m = 0.3", f"x_m = {person_x}")
    both = write(tmp_path, "both", camera(duration, "both") + facade + person)
    wall = write(tmp_path, "wall", camera(duration, "wall") + facade)
    out = {}
    for name, path in (("both", both), ("wall", wall)):
        code, _, err = run_cli("render", path, "-o", tmp_path / f"{name}.wav", "--preset", preset,
                               "--set", "audio.ceiling_dbfs=0")
        assert code == 0, err
        out[name], sr = sf.read(tmp_path / f"{name}.wav")
    person = out["both"] - out["wall"]

    def level(x, face_m):              # a 0.5 s window centred where the face is face_m away
        tc = (Y0 - 0.25 - face_m) / SPEED
        a, b = int((tc - 0.25) * sr), int((tc + 0.25) * sr)
        return 20 * np.log10(np.sqrt((x[max(a, 0):b] ** 2).mean()) + 1e-12)

    faces = np.linspace(4.5, 1.1, 8)   # (the first window must start after 0 s: 4.5 m)
    lv = np.array([level(person, f) for f in faces])
    wall_lv = np.array([level(out["wall"], f) for f in faces])
    assert lv[-1] - lv[0] >= 18.0 * (4.5 - 1.1) / (4.7 - 1.1), np.round(lv, 1)   # the law: 21.7 dB here
    assert np.all(np.diff(lv) >= -1.0), np.round(lv, 1)
    assert wall_lv.max() - wall_lv.min() <= 1.0, np.round(wall_lv, 1)


@pytest.mark.parametrize("offset", [0.0, 0.25])
def test_the_voice_cap_keeps_both_walls_of_a_door(tmp_path, run_cli, offset):
    """A 1 m door 2 m ahead in a wall across the view: with `default` (48 voices) both door walls
    sound and the left/right balance follows the scene (the geometry is symmetric about the door,
    within 3 dB; measured on the WAV's channels)."""
    from e2e.walktools import door

    scene = write(tmp_path, f"door{offset}", camera(1.0, "door") + door(offset, 1.0, 2.0))
    code, _, err = run_cli("render", scene, "-o", tmp_path / "d.wav", "--preset", "default")
    assert code == 0, err
    x, sr = sf.read(tmp_path / "d.wav")
    mid = x[int(0.2 * sr): int(0.8 * sr)]
    left, right = np.sqrt((mid ** 2).mean(axis=0))
    assert abs(20 * np.log10(left / right)) <= 3.0, (left, right)   # measured 0.1 and -1.1 dB (a loudest-48 cut: -8.5)


@pytest.mark.parametrize("other", [
    '[[object]]\nkind = "person"\nx_m = 0.9\ny_m = 3.0\n',                                   # a second person, standing
    '[[object]]\nkind = "box"\nx_m = 1.4\ny_m = 3.5\nwidth_m = 1.8\nlength_m = 4.5\nheight_m = 1.5\n',  # a parked car
])
def test_a_walker_beside_another_object_follows_its_own_law(tmp_path, run_cli, other):
    """Person A approaches at x = -0.5 from 5 m; beside it stands another person or a parked car.
    A's part of the WAV (the mix minus the scene without A) rises by the law for its own distance
    (measured 20.9 dB beside the person, 21.0 dB beside the car, from 4.5 to 1.1 m; law 21.7 dB)."""
    duration = 3.6
    walker = f'[[object]]\nkind = "person"\nx_m = -0.5\ny_m = {Y0}\nvelocity_mps = [0.0, {-SPEED}]\n'
    both = write(tmp_path, "both", camera(duration, "both") + other + walker)
    rest = write(tmp_path, "rest", camera(duration, "rest") + other)
    out = {}
    for name, path in (("both", both), ("rest", rest)):
        code, _, err = run_cli("render", path, "-o", tmp_path / f"{name}.wav", "--preset", "visual-system",
                               "--set", "audio.ceiling_dbfs=0")
        assert code == 0, err
        out[name], sr = sf.read(tmp_path / f"{name}.wav")
    person = out["both"] - out["rest"]

    def level(x, face_m):
        tc = (Y0 - 0.25 - face_m) / SPEED
        a, b = int((tc - 0.25) * sr), int((tc + 0.25) * sr)
        return 20 * np.log10(np.sqrt((x[max(a, 0):b] ** 2).mean()) + 1e-12)

    faces = np.linspace(4.5, 1.1, 8)
    lv = np.array([level(person, f) for f in faces])
    law = 30.0 / 4.7 * (4.5 - 1.1)          # visual-system: -30 dB over 0.3-5 m, linear in dB
    assert lv[-1] - lv[0] >= law - 4.0, np.round(lv, 1)
    assert np.all(np.diff(lv) >= -1.0), np.round(lv, 1)
