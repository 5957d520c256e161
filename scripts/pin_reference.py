#!/usr/bin/env python3
"""Pinocchio reference for `plant dynamics`: the same JSON in, the same JSON out.

Usage: pin_reference.py MODEL.urdf [--frame head_point] < states.json > results.json

stdin:  {"states":[{"q":[n],"qd":[n],"qdd":[n]}]}
stdout: {"results":[{"tau":[n],"M":[[n]xn],"g":[n],"head_position":[3],"head_jacobian":[[n]x3]}]}

Everything is in the URDF's root frame (fixed base), SI units, joints in the order
joint1..jointN (the paper's q1..qN), mapped to Pinocchio's own indices BY NAME:
Pinocchio numbers joints depth-first through the URDF tree, which need not be our order.

- tau = rnea(q, qd, qdd) + D qd, D the URDF's <dynamics damping> (Eq. (5) with friction);
  Pinocchio's parse of the damping is checked against our own parse of the file.
- M = crba(q), upper triangle symmetrised (Pinocchio fills only the upper one).
- g = computeGeneralizedGravity(q).
- head_position = placement of frame `--frame` in the root frame.
- head_jacobian = linear rows of its frame Jacobian, LOCAL_WORLD_ALIGNED (the point's
  velocity in root-frame axes), 3 rows of n.

Errors go to stderr with a non-zero exit.
"""

import argparse
import json
import re
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin


def fail(msg):
    print(f"pin_reference.py: {msg}", file=sys.stderr)
    sys.exit(2)


def urdf_damping(path):
    """Our own parse of <dynamics damping> per movable joint name (0 when absent)."""
    root = ET.parse(path).getroot()
    out = {}
    for j in root.iter("joint"):
        if j.get("type") in ("fixed", None):
            continue
        dyn = j.find("dynamics")
        out[j.get("name")] = float(dyn.get("damping", "0")) if dyn is not None else 0.0
    return out


def joint_order(model):
    """Our joint names joint1..jointN with their Pinocchio q and v indices."""
    names = [n for n in model.names[1:]]
    numbered = sorted((int(m.group(1)), n) for n in names if (m := re.fullmatch(r"joint(\d+)", n)))
    want = [f"joint{k}" for k in range(1, len(names) + 1)]
    if [n for _, n in numbered] != want:
        fail(f"expected movable joints named joint1..joint{len(names)}, found {names}")
    order = []
    for name in want:
        jid = model.getJointId(name)
        j = model.joints[jid]
        if j.nq != 1 or j.nv != 1:
            fail(f"{name}: only 1-dof joints are supported (nq={j.nq}, nv={j.nv})")
        order.append((name, j.idx_q, j.idx_v))
    return order


def vector(state, key, k, n):
    v = state.get(key)
    if not isinstance(v, list) or len(v) != n:
        fail(f"state {k}: `{key}` must be a list of {n} numbers")
    return np.array(v, dtype=float)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf")
    ap.add_argument("--frame", default="head_point")
    args = ap.parse_args()

    try:
        model = pin.buildModelFromUrdf(args.urdf)
    except Exception as e:  # noqa: BLE001 - any parse failure is a user-facing error
        fail(f"cannot load {args.urdf}: {e}")
    data = model.createData()
    order = joint_order(model)
    n = len(order)
    iq = np.array([o[1] for o in order])
    iv = np.array([o[2] for o in order])

    damping = urdf_damping(args.urdf)
    for name, _, v in order:
        if abs(model.damping[v] - damping.get(name, 0.0)) > 1e-15:
            fail(f"{name}: Pinocchio read damping {model.damping[v]}, the file says {damping.get(name)}")
    d = np.array([damping[name] for name, _, _ in order])

    if not model.existFrame(args.frame):
        fail(f"no frame `{args.frame}` in {args.urdf}")
    fid = model.getFrameId(args.frame)

    try:
        states = json.load(sys.stdin)["states"]
    except Exception as e:  # noqa: BLE001
        fail(f'stdin is not {{"states":[...]}}: {e}')

    results = []
    for k, s in enumerate(states):
        # Ours -> Pinocchio's numbering.
        q = np.zeros(model.nq)
        qd = np.zeros(model.nv)
        qdd = np.zeros(model.nv)
        q[iq] = vector(s, "q", k, n)
        qd[iv] = vector(s, "qd", k, n)
        qdd[iv] = vector(s, "qdd", k, n)

        tau = pin.rnea(model, data, q, qd, qdd).copy() + model.damping * qd
        m = pin.crba(model, data, q).copy()
        m = np.triu(m) + np.triu(m, 1).T
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        head = data.oMf[fid].translation.copy()
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, :]

        # Pinocchio's numbering -> ours.
        results.append(
            {
                "tau": tau[iv].tolist(),
                "M": m[np.ix_(iv, iv)].tolist(),
                "g": g[iv].tolist(),
                "head_position": head.tolist(),
                "head_jacobian": jac[:, iv].tolist(),
            }
        )
    # Sanity: the damping we add is the file's, in our order.
    assert np.allclose(model.damping[iv], d)
    json.dump({"results": results}, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
