#!/usr/bin/env python3
"""A biped controller in Python: the posture-hold PD law of `controller/src/posture.rs`, speaking
the real messages over iceoryx2 to the Rust plant.

    python examples/python/controller.py --domain biped [--wait hybrid] [--spin-us 200]

It subscribes to `{domain}/plant/state` and answers every state with a `TorqueCmd` on
`{domain}/controller/torque` whose `state_seq` is the state's `seq` (what a lockstep plant waits
for), stamped with CLOCK_MONOTONIC (`stamp_state_received_ns`, `stamp_publish_ns`), the law's
`compute_ns`, and `controller_id` = this process's pid. After each torque it notifies
`{domain}/controller/torque/notify`: the lockstep plant spins only 50 us for the answer and
then sleeps on that event, so without the notify every answer slower than the spin would be
seen only when the plant's wait times out (`plant.fallback_after`, 50 ms), and the plant would
run at a few periods per second instead of thousands.

Waiting for states (`--wait`):

- `busy`: spin on the subscriber. Lowest latency, but it burns a whole core; on a 2-core
  machine shared with the plant and vision that starves them.
- `event`: sleep on `{domain}/plant/state/notify` (the Rust plant notifies after every
  state). No CPU while idle; each state costs a wake-up (tens of us).
- `hybrid` (default): spin `--spin-us` (default 200 us), then sleep on the event. In lockstep
  the next state comes one integration step after the torque, well within the spin, so the
  round trip is busy-poll fast; an idle or real-time plant lets the process sleep.

Measured on the 2-core dev VM (lockstep `paper`, plant + vision + this process, machine
otherwise quiet), the plant's round trip p50 is 16-31 us with `hybrid` or `busy` and about
30 us with `event`. The Rust posture controller gets 17-37 us under the same conditions.
About 9 us of that is this process: copying the state out, the PD in pure Python (about 5 us)
and publish + notify. The spread comes from the plant: it catches the torque inside its
50 us spin, or it has already gone to sleep on the event. With another CPU hog on the
machine, the spinning modes degrade most and `event` least.

Exits when a state carries the SHUTDOWN flag (the plant ended the run), on SIGTERM or SIGINT;
in every case it deletes its ports and node (and the domain's last iceoryx2 file if it is the
last node), so nothing is left in /dev/shm.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from typing import Optional

import iceoryx2 as iox2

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


_stop = False


def _on_signal(signum: int, _frame: object) -> None:
    global _stop
    _stop = True


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default=wire.DEFAULT_DOMAIN, help="run prefix of the services")
    ap.add_argument("--wait", choices=["busy", "event", "hybrid"], default="hybrid")
    ap.add_argument("--spin-us", type=float, default=200.0, help="hybrid: spin this long first")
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

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)

    pid = os.getpid()
    part = wire.Participant(args.domain, "py-controller")
    try:
        return run(part, args, pid)
    except wire.IpcError as e:
        print(f"py-controller {pid}: {e}", file=sys.stderr)
        return 1
    finally:
        part.close()


def run(part: wire.Participant, args: argparse.Namespace, pid: int) -> int:
    state_sub = part.subscriber("state")
    torque_pub = part.publisher("torque")
    listener = part.listener("state") if args.wait != "busy" else None
    state_name = wire.service_name(args.domain, "state")
    print(
        f"py-controller {pid}: posture law, {args.wait} wait; "
        f"waiting for the plant on {state_name}",
        file=sys.stderr,
        flush=True,
    )

    law = PostureHold()
    state = wire.PlantState()
    cmd = wire.TorqueCmd(controller_id=pid, flags=wire.TorqueFlags.POSTURE_HOLD)
    spin_ns = int(args.spin_us * 1000) if args.wait == "hybrid" else 0
    notify = not args.no_notify
    receive = state_sub.receive
    memmove = wire.ctypes.memmove
    state_addr = wire.ctypes.addressof(state)
    state_size = wire.ctypes.sizeof(state)
    clock = time.clock_gettime_ns
    mono = time.CLOCK_MONOTONIC
    wait_timeout = iox2.Duration.from_millis(100)
    last_note = time.monotonic()
    seq = 0
    reason = "interrupted"

    while not _stop:
        # Wait for the next state: spin (busy, or hybrid for spin_ns), then sleep on the event.
        sample = receive()
        if sample is None:
            if spin_ns:
                t0 = clock(mono)
                while sample is None and clock(mono) - t0 < spin_ns:
                    sample = receive()
            if sample is None:
                if listener is not None:
                    try:
                        # A notify that came between the receive above and this wait is still
                        # pending, so the wait returns at once: no lost wake-up.
                        listener.timed_wait(wait_timeout)
                    except iox2.ListenerWaitError:
                        pass  # interrupted by a signal: the loop condition decides
                if time.monotonic() - last_note > 2.0:
                    print(
                        f"py-controller {pid}: still waiting for the plant on {state_name}",
                        file=sys.stderr,
                        flush=True,
                    )
                    last_note = time.monotonic()
                continue
        # Answer the newest state only: drain what else is queued.
        while sample is not None:
            memmove(state_addr, sample.payload_ptr, state_size)
            sample.delete()
            sample = receive()
        received = clock(mono)
        if state.flags & wire.StateFlags.SHUTDOWN:
            reason = "the plant ended the run"
            break
        t0 = clock(mono)
        tau = law.torque(state.q[:], state.qd[:], state.support)
        compute = clock(mono) - t0
        cmd.seq = seq
        cmd.state_seq = state.seq
        cmd.stamp_state_received_ns = received
        cmd.compute_ns = compute
        cmd.tau[:] = tau
        torque_pub.publish(cmd, notify)
        seq += 1
        last_note = time.monotonic()

    print(f"py-controller {pid}: {reason}; answered {seq} states", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
