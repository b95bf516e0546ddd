"""The blind-grasp episode as an MP4 (issue 10 item 4; the paper's supplementary video, Fig. 14 b-c).

:func:`write_episode_video` takes one trial recorded with ``record_video=True``
(:class:`experiments._blind_trial.TrialResult`: ``arrays["frames"]`` (F, H, W, 3) uint8 RGB from the
task's camera at the spec's ``video_fps``, ``arrays["tcp_m"]`` (S, 3) at the control rate) and writes it
with opencv's ``mp4v`` codec, drawing into each frame:

* a top-view inset of the TCP path so far with the object's true position (and where the policy located
  it, once found);
* the elapsed time and the phase (searching / found / grasped, from ``found_s`` and ``grasp_s``);
* at the end, held for :data:`RESULT_HOLD_S`, the recognition result (predicted geometry and stiffness
  against the truth).

Frames and TCP samples are time-aligned by their count over the episode (both span ``episode_s``), so
the inset does not depend on how the env decimates its frames. :func:`check_video` reopens the file and
counts its frames. Needs only numpy and opencv (no pybullet).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple

import cv2
import numpy as np

RESULT_HOLD_S = 2.0  # the final frame with the recognition result is held this long [s]
INSET_PX = 150  # side of the top-view inset [px]
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_GREEN, _RED, _WHITE, _YELLOW, _CYAN = (60, 200, 60), (60, 60, 230), (255, 255, 255), (0, 220, 255), (255, 220, 0)


def phase_at(t_s: float, found_s: Optional[float], grasp_s: Optional[float]) -> str:
    """The episode's phase at time ``t_s`` [s]: ``searching`` before the locating disturbance, ``found``
    until the device reports READY, ``grasped`` after."""
    if grasp_s is not None and t_s >= grasp_s:
        return "grasped"
    if found_s is not None and t_s >= found_s:
        return "found"
    return "searching"


class _TopView:
    """World (x, y) [m] -> inset pixel (u, v): x to the right, y up, equal scale, a 15 mm margin."""

    def __init__(self, xy: np.ndarray, origin: Tuple[int, int]):
        lo, hi = xy.min(axis=0) - 0.015, xy.max(axis=0) + 0.015
        self.centre = (lo + hi) / 2.0
        self.scale = (INSET_PX - 10) / max(float(np.max(hi - lo)), 0.02)  # px/m
        self.origin = origin

    def __call__(self, p: Sequence[float]) -> Tuple[int, int]:
        d = (np.asarray(p[:2], dtype=float) - self.centre) * self.scale
        return (int(round(self.origin[0] + INSET_PX / 2 + d[0])), int(round(self.origin[1] + INSET_PX / 2 - d[1])))


def _text(img: np.ndarray, s: str, org: Tuple[int, int], colour=_WHITE, scale: float = 0.5) -> None:
    (tw, th), base = cv2.getTextSize(s, _FONT, scale, 1)
    x, y = org
    y0, y1, x1 = max(0, y - th - 3), min(img.shape[0], y + base + 1), min(img.shape[1], x + tw + 3)
    img[y0:y1, max(0, x - 3):x1] //= 3  # a darkened box behind the text: readable on any part of the scene
    cv2.putText(img, s, org, _FONT, scale, colour, 1, cv2.LINE_AA)


def _inset(img: np.ndarray, view: _TopView, path: np.ndarray, obj_xy, located_xy) -> None:
    x0, y0 = view.origin
    roi = img[y0:y0 + INSET_PX, x0:x0 + INSET_PX]
    roi[:] = (0.35 * roi).astype(np.uint8)  # darkened background so the path reads
    cv2.rectangle(img, (x0, y0), (x0 + INSET_PX - 1, y0 + INSET_PX - 1), _WHITE, 1)
    cv2.circle(img, view(obj_xy), 5, _RED, -1)
    if len(path) > 1:
        pts = np.array([view(p) for p in path], dtype=np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, _YELLOW, 1, cv2.LINE_AA)
    if len(path):
        cv2.circle(img, view(path[-1]), 3, _YELLOW, -1)
    if located_xy is not None:
        cv2.drawMarker(img, view(located_xy), _CYAN, cv2.MARKER_TILTED_CROSS, 9, 2)
    _text(img, "top view", (x0 + 4, y0 + INSET_PX - 6), scale=0.4)


def write_episode_video(path: Path | str, summary: Dict[str, Any], arrays: Dict[str, np.ndarray],
                        recognition: Optional[Dict[str, Any]], fps: float) -> Dict[str, Any]:
    """Write the annotated MP4 of one recorded trial.

    ``summary``/``arrays``: the trial's (``frames`` required); ``recognition``: ``{"geometry", "stiffness"}``
    predicted by the fitted recognizer, or None (no feature: shown as not recognised); ``fps``: the frames'
    rate [1/s]. Returns ``{"file", "frames", "width", "height", "fps"}`` as written.
    """
    frames = arrays.get("frames")
    if frames is None or len(frames) == 0:
        raise ValueError("the trial has no frames: re-run it with record_video=True")
    frames = np.asarray(frames, dtype=np.uint8)
    n, h, w = frames.shape[:3]
    tcp = np.asarray(arrays["tcp_m"], dtype=float)
    episode_s = float(summary["episode_s"])
    obj_xy = summary["object_xy_m"]
    located = summary.get("located_xy_m")
    found_s, grasp_s = summary.get("found_s"), summary.get("grasp_s")
    marks = [obj_xy] + ([located] if located is not None else [])
    view = _TopView(np.vstack([tcp[:, :2], np.asarray(marks, dtype=float)]), (w - INSET_PX - 6, 6))
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)  # cv2 picks the container from the suffix
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"opencv cannot write an mp4v file at {tmp}")
    try:
        img = None
        for j in range(n):
            t = (j + 1) * episode_s / n  # frame j closes the (j+1)-th of n equal slices of the episode
            s = min(len(tcp), int(round(t / episode_s * len(tcp))))
            img = cv2.cvtColor(frames[j], cv2.COLOR_RGB2BGR)
            ph = phase_at(t, found_s, grasp_s)
            _inset(img, view, tcp[:s, :2], obj_xy, located if ph != "searching" else None)
            _text(img, f"t = {t:5.2f} s", (8, 20))
            _text(img, f"phase: {ph}", (8, 40), _YELLOW if ph == "searching" else _GREEN)
            _text(img, f"{summary['scene']} scene, seed {summary['seed']}", (8, h - 10), scale=0.4)
            writer.write(img)
        _result_card(img, summary, recognition)
        for _ in range(int(round(RESULT_HOLD_S * fps))):
            writer.write(img)
    finally:
        writer.release()
    tmp.replace(path)
    return {"file": path.name, "frames": n + int(round(RESULT_HOLD_S * fps)), "width": w, "height": h,
            "fps": float(fps)}


def _result_card(img: np.ndarray, summary: Dict[str, Any], recognition: Optional[Dict[str, Any]]) -> None:
    """Draw the recognition result against the truth on the last frame (in place)."""
    h, w = img.shape[:2]
    y0 = h // 2 - 45
    img[y0:y0 + 90] = (0.3 * img[y0:y0 + 90]).astype(np.uint8)
    truth = f"truth:      {summary['category']} / {summary['material']}"
    if recognition is None:
        _text(img, "no grasp feature: not recognised", (12, y0 + 25), _RED, 0.55)
    else:
        ok = recognition["geometry"] == summary["category"] and recognition["stiffness"] == summary["material"]
        _text(img, f"recognised: {recognition['geometry']} / {recognition['stiffness']}", (12, y0 + 25),
              _GREEN if ok else _RED, 0.55)
    _text(img, truth, (12, y0 + 50), _WHITE, 0.55)
    _text(img, "lifted and held" if summary["success"] else "not lifted and held", (12, y0 + 75),
          _GREEN if summary["success"] else _RED, 0.5)


def check_video(path: Path | str) -> Tuple[int, int, int]:
    """(frames, width, height) of an MP4 as opencv reads it back; raises when it does not open."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise RuntimeError(f"opencv cannot open {path}")
    try:
        n = 0
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        while True:
            ok, _ = cap.read()
            if not ok:
                break
            n += 1
    finally:
        cap.release()
    return n, w, h
