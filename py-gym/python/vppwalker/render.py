"""A 2-D stick figure with ground reaction forces, drawn with numpy alone (``rgb_array``)."""

from __future__ import annotations

import numpy as np

# Indices into the skeleton's named points (env_core::body::Point order).
HAT, HEEL_L, BALL_L, HEEL_R, BALL_R, ANKLE_L, KNEE_L, HIP, KNEE_R, ANKLE_R = (
    4, 9, 10, 11, 12, 13, 14, 15, 16, 17,
)
_LEFT = [(HIP, KNEE_L), (KNEE_L, ANKLE_L), (ANKLE_L, HEEL_L), (HEEL_L, BALL_L), (ANKLE_L, BALL_L)]
_RIGHT = [(HIP, KNEE_R), (KNEE_R, ANKLE_R), (ANKLE_R, HEEL_R), (HEEL_R, BALL_R), (ANKLE_R, BALL_R)]
_CONTACTS = [HEEL_L, BALL_L, HEEL_R, BALL_R]

WIDTH, HEIGHT, SCALE = 480, 320, 160.0  # pixels, pixels per metre


def _line(img: np.ndarray, a: np.ndarray, b: np.ndarray, color: tuple[int, int, int], w: int = 2) -> None:
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 2
    xs = np.linspace(a[0], b[0], n).round().astype(int)
    ys = np.linspace(a[1], b[1], n).round().astype(int)
    for dx in range(-(w // 2), w - w // 2):
        for dy in range(-(w // 2), w - w // 2):
            x, y = xs + dx, ys + dy
            ok = (x >= 0) & (x < img.shape[1]) & (y >= 0) & (y < img.shape[0])
            img[y[ok], x[ok]] = color


def draw(points: np.ndarray, forces: np.ndarray, body_weight: float, edge_x: float, drop: float) -> np.ndarray:
    """An (HEIGHT, WIDTH, 3) uint8 image centred on the hip. ``points`` (18, 2) m, ``forces``
    (4, 2) N; GRF arrows are 0.4 m per body weight."""
    img = np.full((HEIGHT, WIDTH, 3), 255, dtype=np.uint8)
    cx = points[HIP, 0]

    def px(p: np.ndarray) -> np.ndarray:
        return np.array([(p[0] - cx) * SCALE + WIDTH / 2, HEIGHT - 30 - p[1] * SCALE])

    # Ground (with a step-down edge if any) and distance ticks every 0.5 m.
    left, right = cx - WIDTH / 2 / SCALE, cx + WIDTH / 2 / SCALE
    if np.isfinite(edge_x):
        _line(img, px(np.array([left, 0.0])), px(np.array([edge_x, 0.0])), (90, 90, 90))
        _line(img, px(np.array([edge_x, 0.0])), px(np.array([edge_x, -drop])), (90, 90, 90))
        _line(img, px(np.array([edge_x, -drop])), px(np.array([right, -drop])), (90, 90, 90))
    else:
        _line(img, px(np.array([left, 0.0])), px(np.array([right, 0.0])), (90, 90, 90))
    for t in np.arange(np.ceil(left * 2) / 2, right, 0.5):
        _line(img, px(np.array([t, 0.0])), px(np.array([t, -0.05])), (160, 160, 160), 1)
    trunk_top = points[HIP] + 2.0 * (points[HAT] - points[HIP])
    _line(img, px(points[HIP]), px(trunk_top), (40, 40, 40), 4)
    for a, b in _RIGHT:
        _line(img, px(points[a]), px(points[b]), (200, 60, 60), 3)
    for a, b in _LEFT:
        _line(img, px(points[a]), px(points[b]), (50, 90, 200), 3)
    for k, c in enumerate(_CONTACTS):
        f = forces[k]
        if np.hypot(*f) > 1e-6 * body_weight:
            tip = points[c] + f / body_weight * 0.4
            _line(img, px(points[c]), px(tip), (30, 160, 30), 2)
    return img
