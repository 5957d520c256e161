#!/usr/bin/env python3
"""A pose estimator in Python that swaps in for the vision process: camera frames in from shared
memory as numpy views (no copy), ψ out, with the hops timed.

    python examples/python/estimator.py --domain biped --map map.json [--once] [--out DIR]

`map.json` is the surveyed course map, `biped course-map --config CONFIG > map.json`: every
marker sphere's centre in the reference frame Σ_R, its radius and colour, Σ_R in the world,
and the prior head position of the first frame. The frames' headers carry the camera's
intrinsics and its nominal mounting on the head.

The method is deliberately simple (the Rust vision process is the model-based GA): each frame
is split by colour into blobs (OpenCV's connected components over a mask of saturated pixels
near each marker colour's hue); each blob is matched to the nearest sphere of its colour as projected by the last
pose; OpenCV's `solvePnPRansac` (from the last pose, robust to wrong matches) and
`solvePnPRefineLM` find the pose from the sphere centres and the blob centroids. A frame gives a
valid ψ with at least 5 spheres agreeing and a reprojection error under 2 px over them; otherwise it is published invalid (2: not visible, 3: not
converged) and the last pose is kept. ψ is the head's pose in Σ_R,
R_T_H = (C_T_R)⁻¹ · (H_T_C)⁻¹.

It writes each ψ to DIR/psi_estimator.csv (as the vision process's psi.csv), and prints, and
writes to DIR/timing_estimator.json, the hops it sees: frame published →
received, the estimate, capture → ψ published; and whether every frame was a view of the
shared memory itself (`zero_copy`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any, Optional

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import biped_ipc as wire  # noqa: E402


def quat_to_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion [w, x, y, z]."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r: np.ndarray) -> list[float]:
    """[w, x, y, z] of a rotation matrix."""
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
    q = [0.0] * 4
    q[0] = (r[k, j] - r[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (r[j, i] + r[i, j]) / s
    q[1 + k] = (r[k, i] + r[i, k]) / s
    return q


def pose(r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A 4x4 homogeneous transform."""
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


class Estimator:
    """Blob centroids matched by prediction, refined by solvePnP."""

    MIN_SPHERES = 5
    MAX_RMS_PX = 2.0

    def __init__(self, course: dict[str, Any]) -> None:
        self.centres = np.array([s["centre"] for s in course["spheres"]], dtype=np.float64)
        colours = [tuple(s["colour"]) for s in course["spheres"]]
        self.palette = sorted(set(colours))
        self.colour_of = np.array([self.palette.index(c) for c in colours])
        ref = course["reference_in_world"]
        cy, sy = math.cos(ref["yaw"]), math.sin(ref["yaw"])
        self.w_t_r = pose(np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]), np.array(ref["position"]))
        self.start_head = np.array(course["start_head"], dtype=np.float64)
        self.c_t_r: Optional[np.ndarray] = None
        # OpenCV's hue (0..180) of each marker colour.
        px = (np.array(self.palette, dtype=np.float32)[None, :, :] * 255).astype(np.uint8)
        self.hues = cv2.cvtColor(px, cv2.COLOR_RGB2HSV)[0, :, 0].astype(np.int16)

    def estimate(self, img: np.ndarray, h: Any) -> tuple[Optional[np.ndarray], int]:
        """C_T_R from one frame, or None with the wire's invalid reason."""
        k = np.array([[h.intrinsics[0], 0, h.intrinsics[2]], [0, h.intrinsics[1], h.intrinsics[3]], [0, 0, 1]])
        h_t_c = pose(quat_to_matrix(*h.mount_orientation), np.array(h.mount_position))
        if self.c_t_r is None:
            w_t_h = pose(np.eye(3), self.start_head)
            self.c_t_r = np.linalg.inv(w_t_h @ h_t_c) @ self.w_t_r
        # Predicted projections of the sphere centres.
        p_c = (self.c_t_r[:3, :3] @ self.centres.T).T + self.c_t_r[:3, 3]
        in_front = p_c[:, 2] > 0.2
        uv = np.full((len(p_c), 2), -1e9)
        uv[in_front] = (k @ (p_c[in_front] / p_c[in_front, 2:3]).T).T[:, :2]
        # Saturated pixels near each marker colour's hue.
        hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)
        hue = hsv[:, :, 0].astype(np.int16)
        vivid = (hsv[:, :, 1] > 110) & (hsv[:, :, 2] > 50)
        obj, pts = [], []
        for ci, h0 in enumerate(self.hues):
            dh = np.abs(hue - h0)
            mask = (vivid & (np.minimum(dh, 180 - dh) < 9)).astype(np.uint8)
            n, _, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
            cands = np.where((self.colour_of == ci) & in_front)[0]
            if n <= 1 or len(cands) == 0:
                continue
            for b in range(1, n):
                if stats[b, cv2.CC_STAT_AREA] < 4:
                    continue
                d = np.linalg.norm(uv[cands] - cents[b], axis=1)
                j = int(np.argmin(d))
                if d[j] < 25.0:
                    obj.append(self.centres[cands[j]])
                    pts.append(cents[b])
        self.last_matches = len(obj)
        if len(obj) < self.MIN_SPHERES:
            return None, wire.PsiInvalid.TARGET_NOT_VISIBLE
        obj_a, pts_a = np.array(obj), np.array(pts, dtype=np.float64)
        rvec, _ = cv2.Rodrigues(self.c_t_r[:3, :3])
        tvec = self.c_t_r[:3, 3].copy().reshape(3, 1)
        # Robust to wrong matches: RANSAC from the last pose, then a refinement on the inliers.
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(
            obj_a, pts_a, k, None, rvec, tvec, useExtrinsicGuess=True,
            iterationsCount=60, reprojectionError=self.MAX_RMS_PX * 1.5,
        )
        if not ok or inliers is None or len(inliers) < self.MIN_SPHERES:
            return None, wire.PsiInvalid.NOT_CONVERGED
        idx = inliers.reshape(-1)
        rvec, tvec = cv2.solvePnPRefineLM(obj_a[idx], pts_a[idx], k, None, rvec, tvec)
        proj, _ = cv2.projectPoints(obj_a[idx], rvec, tvec, k, None)
        rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - pts_a[idx]) ** 2, axis=1))))
        self.last_rms = rms
        if rms > self.MAX_RMS_PX:
            return None, wire.PsiInvalid.NOT_CONVERGED
        r, _ = cv2.Rodrigues(rvec)
        self.c_t_r = pose(r, tvec.reshape(3))
        return self.c_t_r, wire.PsiInvalid.NONE


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default=wire.DEFAULT_DOMAIN)
    ap.add_argument("--map", required=True, help="the course map of `biped course-map`")
    ap.add_argument("--once", action="store_true", help="exit when the plant ends its run")
    ap.add_argument("--out", help="where to write timing_estimator.json")
    args = ap.parse_args(argv)
    with open(args.map, encoding="utf-8") as f:
        course = json.load(f)
    node = wire.Node(args.domain, "py-estimator")
    try:
        return run(node, course, args)
    except wire.IpcError as e:
        print(f"py-estimator: {e}", file=sys.stderr)
        return 1
    finally:
        node.close()


def run(node: wire.Node, course: dict[str, Any], args: argparse.Namespace) -> int:
    frames = node.input("image")
    psi_out = node.output("psi")
    print(f"py-estimator: waiting for frames on {wire.service_name(args.domain, 'image')}", file=sys.stderr, flush=True)
    est, run_id, seq = Estimator(course), None, 0
    rows: list[str] = ["t,state_seq,frame_seq,valid,reason,x,y,z,qw,qx,qy,qz"]
    counts = {"frames": 0, "valid": 0, "zero_copy": 0, "refused": 0}
    while True:
        frame = node.next(frames)
        if frame is None:
            break
        received = wire.monotonic_ns()
        h = frame.header
        if h.run_id != run_id:
            est, run_id = Estimator(course), h.run_id
        if h.flags & wire.FrameFlags.SHUTDOWN:
            frame.release()
            if args.once:
                break
            continue
        if h.encoding != wire.Encoding.RGB8:
            counts["refused"] += 1
            frame.release()
            continue
        counts["frames"] += 1
        node.hop("frame_published_to_estimator", h.stamp_publish_ns, received)
        img = frame.pixels()
        # The array is a view of the sample in shared memory: its data pointer is the sample's.
        if img.__array_interface__["data"][0] == frame.address() and not img.flags.owndata:
            counts["zero_copy"] += 1
        t0 = wire.monotonic_ns()
        c_t_r, reason = est.estimate(img, h)
        node.hop("estimate", t0, wire.monotonic_ns())
        if os.environ.get("BIPED_DEBUG"):
            print(f"frame {h.seq} t {h.t_sim:.3f} matches {getattr(est, 'last_matches', 0)} rms {getattr(est, 'last_rms', -1):.2f} reason {reason}", file=sys.stderr)
        msg = wire.HeadPose(
            run_id=h.run_id,
            seq=seq,
            frame_seq=h.seq,
            state_seq=h.state_seq,
            stamp_capture_ns=h.stamp_capture_ns,
            t_sim_capture=h.t_sim,
            source=wire.PoseSource.VISION,
        )
        if c_t_r is not None:
            h_t_c = pose(quat_to_matrix(*h.mount_orientation), np.array(h.mount_position))
            r_t_h = np.linalg.inv(c_t_r) @ np.linalg.inv(h_t_c)
            msg.position[:] = list(r_t_h[:3, 3])
            msg.orientation[:] = matrix_to_quat(r_t_h[:3, :3])
            msg.quality = 1.0
            msg.valid = 1
            counts["valid"] += 1
        else:
            msg.invalid_reason = reason
        frame.release()
        psi_out.publish(msg)
        rows.append(
            f"{h.t_sim},{h.state_seq},{h.seq},{msg.valid},{msg.invalid_reason},"
            + ",".join(str(v) for v in list(msg.position) + list(msg.orientation))
        )
        node.hop("capture_to_psi_published", h.stamp_capture_ns, msg.stamp_publish_ns)
        seq += 1
    print(f"py-estimator: {counts}", file=sys.stderr, flush=True)
    print(node.timings.table(), file=sys.stderr, flush=True)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, "timing_estimator.json"), "w", encoding="utf-8") as f:
            json.dump({"counts": counts, "timings": node.timings.summaries()}, f, indent=1)
        with open(os.path.join(args.out, "psi_estimator.csv"), "w", encoding="utf-8") as f:
            f.write("\n".join(rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
