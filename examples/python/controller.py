#!/usr/bin/env python3
"""A biped controller in Python: the posture-hold PD law of `laws/src/posture.rs`, speaking the
real messages over iceoryx2 to the Rust plant through `biped_ipc.Node`, the same node runtime
the Rust processes use.

    python examples/python/controller.py --domain biped [--spin-us 200] [--once]

It subscribes to `{domain}/plant/state` and answers every state with a `TorqueCmd` on
`{domain}/controller/torque` whose `run_id` and `state_seq` are the state's (what a lockstep
plant waits for), stamped with CLOCK_MONOTONIC (`stamp_state_received_ns`; `stamp_publish_ns`
is filled by `Publisher.publish`), the law's `compute_ns`, and `controller_id` = this process's
pid. After each torque it notifies `{domain}/controller/torque/notify`: the lockstep plant
spins 50 us for the answer and then sleeps on that event, so without the notify every answer
slower than the spin would be seen only when the plant's wait times out
(`plant.fallback_after`).

Waiting for states: spin `--spin-us`, then sleep on `{domain}/plant/state/notify` (the plant
notifies after every state). In lockstep the next state comes one integration step after the
torque, within the spin; an idle or real-time plant lets the process sleep.

A state of a new plant run (another `run_id`) starts the law afresh. With `--once` it exits
when a state carries the SHUTDOWN flag (the plant ended the run); else it waits for the next
run. On SIGTERM or SIGINT it sends a last command flagged SHUTDOWN (the plant's fallback takes
over at once), deletes its ports and node (and the domain's last iceoryx2 file if it is the
last node), so nothing is left in /dev/shm.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Optional

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import biped_ipc as wire  # noqa: E402

# The leg joints whose meaning swaps at a support switch, (old index, new index), angle sign
# flipped (`common::joints::LEG_SWAP`).
LEG_SWAP = [(1, 6), (2, 5), (3, 4), (4, 3), (5, 2), (6, 1)]

# Gains of `PostureHold`: legs, trunk and neck 400 N.m/rad, 20 N.m.s/rad; the light arm links
# (indices 10..15) 10 N.m/rad, 0.3 N.m.s/rad. Index 0 (joint 1, the support-foot pivot) is
# unactuated: tau[0] stays exactly 0.
KP = [0.0] + [10.0 if 10 <= k < 16 else 400.0 for k in range(1, wire.N_JOINTS)]
KD = [0.0] + [0.3 if 10 <= k < 16 else 20.0 for k in range(1, wire.N_JOINTS)]


class PostureHold:
    """Hold the posture of the first observed state with a joint-space PD; at a support
    switch the legs swap roles, and so does the held posture (as posture.rs does)."""

    def __init__(self) -> None:
        self.target: Optional[list[float]] = None
        self.support: Optional[int] = None

    def torque(self, q: list[float], qd: list[float], support: int) -> list[float]:
        if self.target is None:
            self.target = list(q)
        target = self.target
        if self.support is not None and self.support != support:
            old = list(target)
            for frm, to in LEG_SWAP:
                target[to] = -old[frm]
        self.support = support
        tau = [0.0] * wire.N_JOINTS
        for k in range(1, wire.N_JOINTS):
            tau[k] = KP[k] * (target[k] - q[k]) - KD[k] * qd[k]
        return tau


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default=wire.DEFAULT_DOMAIN, help="run prefix of the services")
    ap.add_argument("--spin-us", type=float, default=200.0, help="spin this long before sleeping")
    ap.add_argument("--once", action="store_true", help="exit when the plant ends its run")
    ap.add_argument(
        "--no-notify",
        action="store_true",
        help="do not notify the torque event (for measuring what the notify buys)",
    )
    args = ap.parse_args(argv)
    try:
        wire.check_domain(args.domain)
    except ValueError as e:
        print(f"py-controller: --domain: {e}", file=sys.stderr)
        return 2
    pid = os.getpid()
    try:
        node = wire.Node(args.domain, "py-controller", spin_us=args.spin_us)
    except wire.IpcError as e:
        print(f"py-controller {pid}: {e}", file=sys.stderr)
        return 1
    try:
        return run(node, args, pid)
    except wire.IpcError as e:
        print(f"py-controller {pid}: {e}", file=sys.stderr)
        return 1
    finally:
        node.close()


def run(node: wire.Node, args: argparse.Namespace, pid: int) -> int:
    states = node.input("state")
    torques = node.output("torque")
    print(
        f"py-controller {pid}: posture law; waiting for the plant on "
        f"{wire.service_name(args.domain, 'state')}",
        file=sys.stderr,
        flush=True,
    )
    law = PostureHold()
    cmd = wire.TorqueCmd(controller_id=pid, flags=wire.TorqueFlags.POSTURE_HOLD)
    notify = not args.no_notify
    run_id = None
    last = None
    seq = 0
    reason = "interrupted"
    while True:
        state = node.next(states)
        if state is None:
            break
        received = wire.monotonic_ns()
        if state.run_id != run_id:
            law, run_id = PostureHold(), state.run_id
        if state.flags & wire.StateFlags.SHUTDOWN:
            last = None
            if args.once:
                reason = "the plant ended the run"
                break
            continue
        node.hop("state_to_controller", state.stamp_publish_ns, received)
        t0 = wire.monotonic_ns()
        tau = law.torque(state.q[:], state.qd[:], state.support)
        compute = wire.monotonic_ns() - t0
        node.timings.record("controller_compute", compute)
        cmd.run_id = state.run_id
        cmd.seq = seq
        cmd.state_seq = state.seq
        cmd.stamp_state_received_ns = received
        cmd.compute_ns = compute
        cmd.tau[:] = tau
        torques.publish(cmd, notify)
        seq += 1
        last = state
    if last is not None:
        # Goodbye: the plant's fallback takes over at once instead of after the silence.
        bye = wire.TorqueCmd(
            run_id=last.run_id,
            seq=seq,
            state_seq=last.seq,
            controller_id=pid,
            flags=wire.TorqueFlags.SHUTDOWN,
        )
        torques.publish(bye)
    print(f"py-controller {pid}: {reason}; answered {seq} states", file=sys.stderr, flush=True)
    print(node.timings.table(), file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
