"""Make the chessboard calibration set in this folder: python samples/calib/make_calib.py [DIR]

A synthetic stereo rig (the true parameters are RIG below and in README.txt) looks at a printed
9x6 chessboard (inner corners; 25 mm squares, a white margin one square wide) in eight poses.
Each view is ray-traced: every pixel is split into 4x4 samples, each sample's ray is intersected
with the board's plane and takes the colour of the board there (black, white, or the grey wall
behind), and the samples are averaged, so the edges are anti-aliased as a camera's pixel area
does. No noise is added (the PNGs stay small); the set is the same on every run.
Writes left_01.png ... left_08.png and right_01.png ... right_08.png (640x480, 8-bit grey).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

#: the rig's true parameters (README.txt states the same)
RIG = {
    "image_size": (640, 480),
    "focal_px": 600.0,              # fx = fy, both cameras
    "cx": 319.5, "cy": 239.5,       # principal point, both cameras
    "baseline_m": 0.060,            # the right camera 60 mm to the left camera's right
    "right_rotation_rad": (0.003, -0.010, 0.002),   # Rodrigues vector of the right camera's rotation
    "distortion": 0.0,              # none
}
PATTERN = (9, 6)                    # inner corners: columns x rows
SQUARE_M = 0.025
SUPERSAMPLE = 4
WALL, WHITE, BLACK = 140.0, 235.0, 25.0

#: board poses in the left camera: (rotation about x, about y, about z in rad; board centre x, y, z in m)
POSES = [
    (0.00, 0.00, 0.00, 0.00, 0.00, 0.55),
    (0.55, 0.00, 0.05, -0.02, 0.03, 0.55),
    (-0.55, 0.10, -0.05, 0.00, -0.03, 0.55),
    (0.10, 0.60, 0.10, -0.06, 0.00, 0.60),
    (-0.10, -0.60, -0.10, 0.04, 0.00, 0.60),
    (0.40, 0.40, 0.25, -0.08, -0.06, 0.62),
    (-0.40, -0.40, -0.25, 0.06, 0.06, 0.62),
    (0.35, -0.45, 0.15, 0.07, -0.07, 0.65),
]


def intrinsics() -> np.ndarray:
    f = RIG["focal_px"]
    return np.array([[f, 0.0, RIG["cx"]], [0.0, f, RIG["cy"]], [0.0, 0.0, 1.0]])


def right_extrinsics() -> tuple[np.ndarray, np.ndarray]:
    """(R, T) with X_right = R @ X_left + T: the right camera's centre is baseline_m along the
    left camera's +x axis, so T = -R @ (baseline, 0, 0)."""
    r = cv2.Rodrigues(np.array(RIG["right_rotation_rad"], np.float64))[0]
    return r, -r @ np.array([RIG["baseline_m"], 0.0, 0.0])


def board_colour(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The board's brightness at board coordinates (m; inner corner 0 at the origin, x along the
    columns, y along the rows), the wall's outside it."""
    cols, rows = PATTERN
    i, j = np.floor(x / SQUARE_M), np.floor(y / SQUARE_M)          # square index; -1 .. cols / rows
    squares = (i >= -1) & (i <= cols - 1) & (j >= -1) & (j <= rows - 1)
    paper = (x >= -2 * SQUARE_M) & (x <= (cols + 1) * SQUARE_M) & (y >= -2 * SQUARE_M) & (y <= (rows + 1) * SQUARE_M)
    black = squares & ((i + j) % 2 == 0)
    return np.where(black, BLACK, np.where(paper, WHITE, WALL))


def render(k: np.ndarray, r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The view of the board posed at X_cam = r @ X_board + t, 8-bit grey."""
    w, h = RIG["image_size"]
    s = SUPERSAMPLE
    off = (np.arange(s) + 0.5) / s - 0.5
    u = (np.arange(w)[None, :, None, None] + off[None, None, None, :])
    v = (np.arange(h)[:, None, None, None] + off[None, None, :, None])
    u, v = np.broadcast_to(u, (h, w, s, s)), np.broadcast_to(v, (h, w, s, s))
    to_board = np.linalg.inv(k @ np.column_stack([r[:, 0], r[:, 1], t]))
    pix = np.stack([u, v, np.ones_like(u)], axis=-1) @ to_board.T
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = pix[..., 0] / pix[..., 2], pix[..., 1] / pix[..., 2]
    grey = np.where(pix[..., 2] > 0, board_colour(x, y), WALL)     # behind the camera: wall
    return np.clip(np.rint(grey.mean(axis=(2, 3))), 0, 255).astype(np.uint8)


def pair(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The left and right views of pose ``n`` (1-based: left_NN.png, right_NN.png)."""
    k = intrinsics()
    r_lr, t_lr = right_extrinsics()
    centre = np.array([(PATTERN[0] - 1) * SQUARE_M / 2, (PATTERN[1] - 1) * SQUARE_M / 2, 0.0])
    ax, ay, az, cx, cy, cz = POSES[n - 1]
    rb = cv2.Rodrigues(np.array([ax, ay, az]))[0]
    tb = np.array([cx, cy, cz]) - rb @ centre                     # the board's centre at (cx, cy, cz)
    return render(k, rb, tb), render(k, r_lr @ rb, r_lr @ tb + t_lr)


def main(argv: list[str]) -> int:
    folder = Path(argv[0]) if argv else Path(__file__).resolve().parent
    folder.mkdir(parents=True, exist_ok=True)
    for n in range(1, len(POSES) + 1):
        left, right = pair(n)
        for side, img in (("left", left), ("right", right)):
            ok, found = cv2.findChessboardCorners(img, PATTERN)
            if not ok:
                raise SystemExit(f"{side}_{n:02d}: the board is not found (a pose leaves the image)")
            cv2.imwrite(str(folder / f"{side}_{n:02d}.png"), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"wrote {2 * len(POSES)} views to {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
