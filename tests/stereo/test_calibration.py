"""Calibration: chessboard views rendered from known intrinsics/extrinsics, JSON forms, refusals."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from sonify.errors import InputError, ParameterError
from sonify.stereo.calibration import (board_points, calibrate, load_calibration,
                                short_calibration)

F, W, H = 600.0, 640, 480
K = np.array([[F, 0, 319.5], [0, F, 239.5], [0, 0, 1]])
BASELINE = 0.063
R_LR = cv2.Rodrigues(np.array([0.004, -0.012, 0.003]))[0]        # right camera slightly rotated
T_LR = np.array([-BASELINE, 0.002, -0.001])                       # X_right = R·X_left + T
SQUARE = 0.025
PATTERN = (9, 6)


def board_image(square_px: int = 40, margin_sq: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A white-bordered 10x7-square board and the homography board-image px → board metres."""
    cols, rows = PATTERN[0] + 1, PATTERN[1] + 1
    m = margin_sq * square_px
    img = np.full((rows * square_px + 2 * m, cols * square_px + 2 * m), 255, np.uint8)
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                img[m + r * square_px: m + (r + 1) * square_px, m + c * square_px: m + (c + 1) * square_px] = 0
    k = SQUARE / square_px
    off = (m + square_px) * k                   # inner corner (0, 0) is one square in from the border
    to_board = np.array([[k, 0, -off], [0, k, -off], [0, 0, 1.0]])
    return img, to_board


def render_views(n: int = 12, seed: int = 0):
    rng = np.random.default_rng(seed)
    board, to_board = board_image()
    lefts, rights = [], []
    for i in range(n):
        rvec = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3)])
        rb = cv2.Rodrigues(rvec)[0]
        centre = np.array([0.1, 0.0625, 0.0])            # board centre in board coordinates
        tb = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.07, 0.07), rng.uniform(0.4, 0.6)]) - rb @ centre
        views = []
        for R, T in ((np.eye(3), np.zeros(3)), (R_LR, T_LR)):
            rc, tc = R @ rb, R @ tb + T
            Hm = K @ np.column_stack([rc[:, 0], rc[:, 1], tc]) @ to_board
            img = cv2.warpPerspective(board, Hm, (W, H), flags=cv2.INTER_LINEAR, borderValue=140)
            img = cv2.GaussianBlur(img, (3, 3), 0.6)
            img = np.clip(img + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)
            views.append(img)
        lefts.append(views[0])
        rights.append(views[1])
    return lefts, rights


def write_views(tmp_path, lefts, rights):
    lp, rp = [], []
    for i, (l, r) in enumerate(zip(lefts, rights)):
        a, b = tmp_path / f"v{i:02d}_left.png", tmp_path / f"v{i:02d}_right.png"
        cv2.imwrite(str(a), l)
        cv2.imwrite(str(b), r)
        lp.append(a)
        rp.append(b)
    return lp, rp


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    d = tmp_path_factory.mktemp("chess")
    return write_views(d, *render_views())


@pytest.fixture(scope="module")
def calibrated(views):
    return calibrate(*views, pattern=PATTERN, square_mm=SQUARE * 1000)


def test_round_trip_recovers_focal_and_baseline(calibrated):
    cal = calibrated
    f1, f2 = cal.full["K1"][0, 0], cal.full["K2"][0, 0]
    t = np.asarray(cal.full["T"]).ravel()
    baseline = float(np.linalg.norm(t))
    print(f"calibration round trip: f = {f1:.2f}/{f2:.2f} px (true {F}), baseline {baseline * 1000:.2f} mm "
          f"(true {np.linalg.norm(T_LR) * 1000:.2f}), rectified baseline {cal.baseline_m * 1000:.2f} mm, "
          f"rms {cal.rms_px:.3f} px, views {cal.full['views_used']}")
    assert abs(f1 - F) / F <= 0.01 and abs(f2 - F) / F <= 0.01
    assert abs(baseline - np.linalg.norm(T_LR)) / np.linalg.norm(T_LR) <= 0.02
    assert abs(cal.baseline_m - np.linalg.norm(T_LR)) / np.linalg.norm(T_LR) <= 0.02
    assert cal.rms_px < 0.5
    assert cal.image_size == (W, H) and not cal.rectified
    assert "reprojection error" in cal.summary() and "views" in cal.summary()


def test_rectification_aligns_rows(calibrated, views):
    """After rectification, the same chessboard corner sits on the same row in both views."""
    cal = calibrated
    from sonify.stereo.calibration import find_corners
    checked = 0
    for lp, rp in zip(*views):
        rl, rr = cal.rectify(cv2.imread(str(lp), cv2.IMREAD_GRAYSCALE), cv2.imread(str(rp), cv2.IMREAD_GRAYSCALE))
        cl, cr = find_corners(rl, PATTERN), find_corners(rr, PATTERN)
        if cl is None or cr is None:
            continue
        checked += 1
        cl, cr = cl.reshape(-1, 2), cr.reshape(-1, 2)
        dy = np.abs(cl[:, 1] - cr[:, 1])
        assert np.median(dy) < 0.3
        assert np.all(cl[:, 0] - cr[:, 0] > 0)      # right x = left x − d, d > 0
        # and the depth from the rectified disparity is the board's (0.4–0.6 m + tilt)
        z = cal.depth(cl[:, 0] - cr[:, 0])
        assert np.all((z > 0.25) & (z < 0.9))
    assert checked >= 5


def test_full_form_json_round_trip(calibrated, tmp_path):
    p = tmp_path / "calib.json"
    calibrated.save(p)
    data = json.loads(p.read_text())
    assert set(data) == {"K1", "D1", "K2", "D2", "R", "T", "image_size", "rms_px", "R1", "R2", "P1", "P2", "Q"}
    back = load_calibration(p)
    for k in ("K1", "D1", "K2", "D2", "R", "T", "R1", "R2", "P1", "P2", "Q"):
        assert np.allclose(back.full[k], calibrated.full[k])
    assert (back.focal_px, back.baseline_m, back.cx, back.cy, back.doffs) == pytest.approx(
        (calibrated.focal_px, calibrated.baseline_m, calibrated.cx, calibrated.cy, calibrated.doffs))
    assert back.source == str(p)


def test_short_form_json_round_trip(tmp_path):
    cal = short_calibration(994.978, 0.193001, (741, 500), doffs=31.086)
    p = tmp_path / "short.json"
    cal.save(p)
    assert json.loads(p.read_text()) == {"focal_px": 994.978, "baseline_m": 0.193001, "cx": 370.0, "cy": 249.5,
                                         "doffs": 31.086, "image_size": [741, 500]}
    back = load_calibration(p)
    assert back.rectified and back.image_size == (741, 500)
    assert float(back.depth(60.0 - 31.086 + 31.086 - 31.086)) == pytest.approx(994.978 * 0.193001 / 60.0 + 0)  # noqa
    left = np.zeros((500, 741), np.uint8)
    assert back.rectify(left, left)[0] is left


def test_depth_formula():
    cal = short_calibration(1000.0, 0.1, (640, 480), doffs=10.0)
    assert float(cal.depth(40.0)) == pytest.approx(1000 * 0.1 / 50.0)
    assert np.isinf(cal.depth(-10.0))
    assert float(cal.disparity(2.0)) == pytest.approx(40.0)


@pytest.mark.parametrize("text, match", [
    ("{", "not valid JSON"),
    ("[1, 2]", "holds a JSON object"),
    ('{"focal_px": 1, "baseline_m": 0.1, "cx": 1, "cy": 1, "doffs": 0}', "image_size must be"),
    ('{"focal_px": 1, "baseline_m": 0.1, "cx": 1, "cy": 1, "image_size": [4, 4]}', "missing doffs"),
    ('{"focal_px": -1, "baseline_m": 0.1, "cx": 1, "cy": 1, "doffs": 0, "image_size": [4, 4]}', "focal_px = -1.0"),
    ('{"focal_px": 1, "baseline_m": 0.1, "cx": 1, "cy": 1, "doffs": 0, "image_size": [4, 4], "f": 2}', "unknown key 'f'"),
    ('{"K1": [[1]], "image_size": [4, 4]}', "missing D1"),
])
def test_bad_calibration_files(tmp_path, text, match):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as e:
        load_calibration(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_missing_calibration_file(tmp_path):
    with pytest.raises(InputError, match="no such calibration file"):
        load_calibration(tmp_path / "nope.json")


def test_refuses_when_pattern_not_found(tmp_path):
    blank = [np.full((H, W), 128, np.uint8)] * 6
    lp, rp = write_views(tmp_path, blank, blank)
    with pytest.raises(InputError, match=r"9x6 chessboard .* found in none of the 6 pairs"):
        calibrate(lp, rp)


def test_refuses_too_few_views(tmp_path):
    lefts, rights = render_views(3, seed=1)
    lp, rp = write_views(tmp_path, lefts, rights)
    with pytest.raises(InputError, match=r"only 3 of 3 pairs .* need at least 5"):
        calibrate(lp, rp)


def test_refuses_wrong_pattern_size(views):
    with pytest.raises(InputError, match="7x5 chessboard"):
        calibrate(views[0][:5], views[1][:5], pattern=(7, 5))


@pytest.mark.parametrize("case", ["count", "not_image", "size"])
def test_refuses_bad_inputs(tmp_path, views, case):
    lp, rp = list(views[0][:5]), list(views[1][:5])
    if case == "count":
        rp = rp[:4]
        match = "same number of left and right images"
    elif case == "not_image":
        bad = tmp_path / "notes_right.png"
        bad.write_text("not an image")
        rp[2] = bad
        match = "notes_right.png: not an image file"
    else:
        small = tmp_path / "small_right.png"
        cv2.imwrite(str(small), np.zeros((240, 320), np.uint8))
        rp[1] = small
        match = "small_right.png: is 320x240 but its left view"
    with pytest.raises(InputError, match=match):
        calibrate(lp, rp)


def test_bad_parameters():
    with pytest.raises(ParameterError):
        calibrate(["a"], ["b"], pattern=(1, 6))
    with pytest.raises(ParameterError):
        calibrate(["a"], ["b"], square_mm=0)


def test_board_points_order():
    pts = board_points((3, 2), 0.1)
    assert pts.shape == (6, 3)
    assert np.allclose(pts[1], [0.1, 0, 0]) and np.allclose(pts[3], [0, 0.1, 0])


@pytest.mark.parametrize("k_scale, rms, baseline, match", [
    (13550 / 600, 0.3, 0.063, r"left focal length came out 13550 px, a 2\.7 degree view for 640 px"),
    (1.0, 3.4, 0.063, r"reprojection error 3\.40 px \(at most 2\)"),
    (1.0, 0.3, 0.0001, r"baseline came out 0\.1 mm"),
])
def test_an_implausible_calibration_is_refused_with_what_to_do(k_scale, rms, baseline, match):
    from sonify.stereo.calibration import check_plausible

    k = np.array([[600.0 * k_scale, 0, 320], [0, 600.0 * k_scale, 240], [0, 0, 1]])
    with pytest.raises(InputError, match=match + r".*tilt the board.*nothing written"):
        check_plausible(k, k, np.array([baseline, 0, 0]), rms, (640, 480), 12)
    sane = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    check_plausible(sane, sane, np.array([0.063, 0, 0]), 0.3, (640, 480), 12)   # a 56 degree, 63 mm rig passes


def test_a_plausible_rig_passes_the_check(calibrated):
    import math

    hfov = 2 * math.degrees(math.atan(calibrated.image_size[0] / 2 / calibrated.focal_px))
    assert calibrated.rms_px < 2.0 and 10 < hfov < 170
