"""The biped wire contract and node runtime for Python peers, over iceoryx2's Python package
(PyPI `iceoryx2`).

The message types, topics, service settings and constants are not written here: they are
made at import from `wire.json` next to this file, the machine-readable contract that
`biped contract --json-out examples/python/wire.json` writes from the Rust declarations
(`common/src/msg.rs`). Every ctypes layout is checked against the offsets in that file at
import, and a Rust test checks that the file is what the code says. So a Python peer agrees
with the Rust processes on all of these, or it fails at import:

- **type name, size and alignment** of the payload (`biped::v2::PlantState`, ...): iceoryx2
  compares them when a process opens a service; a mismatch fails with `IncompatibleTypes`.
  The type names carry the wire version.
- **service settings** (history, subscriber buffer, max publishers / subscribers / nodes,
  safe overflow): opening requires the existing service to offer at least what is asked for.
- **names**: services are `{domain}/{path}` and nodes `{domain}.{role}-{pid}`, within
  iceoryx2's default prefix and config (keep them: a peer with another prefix does not fail,
  it silently opens its *own* services that nobody else publishes to).
- **notify after every send**: each topic has an event service `{service}/notify`; readers
  sleep on it (the lockstep plant spins 50 us, then sleeps), so a writer that does not
  notify is seen only when the reader's wait times out.

`Node` is the same small runtime the Rust processes use (`ipc::node`): join a domain, open
inputs and outputs, wait for the newest input, stop on SIGINT/SIGTERM, time each hop, say
what the process waits for.
"""

from __future__ import annotations

import ctypes
import gc
import json
import os
import re
import signal
import sys
import time
from typing import Any, Optional, Type

import iceoryx2 as iox2

_HERE = os.path.dirname(os.path.abspath(__file__))
CONTRACT: dict[str, Any] = json.load(open(os.path.join(_HERE, "wire.json"), encoding="utf-8"))

N_JOINTS = 17
NO_SEQ = 2**64 - 1
WIRE_VERSION: int = CONTRACT["version"]

_SCALARS: dict[str, Any] = {
    "u8": ctypes.c_uint8,
    "u32": ctypes.c_uint32,
    "u64": ctypes.c_uint64,
    "f32": ctypes.c_float,
    "f64": ctypes.c_double,
}


def _message_type(name: str, spec: dict[str, Any]) -> Type[ctypes.Structure]:
    """A ctypes.Structure for one message of the contract, checked against its offsets."""
    fields = []
    for f in spec["fields"]:
        t = _SCALARS[f["type"]]
        fields.append((f["name"], t * f["count"] if f["count"] > 1 else t))
    type_name = spec["type_name"]
    cls = type(
        name,
        (ctypes.Structure,),
        {
            "_fields_": fields,
            "__doc__": spec["doc"],
            # iceoryx2's Python package takes the type name from this static method.
            "type_name": staticmethod(lambda: type_name),
        },
    )
    # Not `assert`: the check must also run under `python -O`.
    if ctypes.sizeof(cls) != spec["size"] or ctypes.alignment(cls) != spec["align"]:
        raise ImportError(f"{name}: ctypes lays it out in {ctypes.sizeof(cls)} bytes, the contract says {spec['size']}")
    for f in spec["fields"]:
        if getattr(cls, f["name"]).offset != f["offset"]:
            raise ImportError(f"{name}.{f['name']}: ctypes offset differs from the contract's {f['offset']}")
    return cls


MESSAGE_TYPES: dict[str, Type[ctypes.Structure]] = {
    name: _message_type(name, spec) for name, spec in CONTRACT["messages"].items()
}
PlantState = MESSAGE_TYPES["PlantState"]
TorqueCmd = MESSAGE_TYPES["TorqueCmd"]
HeadPose = MESSAGE_TYPES["HeadPose"]
FrameHeader = MESSAGE_TYPES["FrameHeader"]


class _Constants:
    """One group of the contract's constants as attributes (`StateFlags.SHUTDOWN`, ...)."""

    def __init__(self, group: str) -> None:
        for c in CONTRACT["constants"][group]:
            setattr(self, c["name"].upper(), c["value"])


StateFlags: Any = _Constants("state_flags")
TorqueFlags: Any = _Constants("torque_flags")
FrameFlags: Any = _Constants("frame_flags")
Encoding: Any = _Constants("encoding")
PsiInvalid: Any = _Constants("psi_invalid")
PoseSource: Any = _Constants("pose_source")

TOPICS: dict[str, dict[str, Any]] = CONTRACT["topics"]

DEFAULT_DOMAIN = "biped"
DOMAIN_MAX_LEN = 32
_DOMAIN_RE = re.compile(r"^[A-Za-z0-9-]+$")


def check_domain(domain: str) -> str:
    """Validates a run prefix with the rules of `ipc::service::Domain`."""
    if not domain:
        raise ValueError("the domain (run prefix) must not be empty")
    if len(domain) > DOMAIN_MAX_LEN:
        raise ValueError(
            f"the domain {domain!r} has {len(domain)} characters, at most {DOMAIN_MAX_LEN} are allowed"
        )
    if not _DOMAIN_RE.match(domain):
        raise ValueError(f"the domain {domain!r} may only contain ASCII letters, digits and '-'")
    return domain


def node_name(domain: str, role: str) -> str:
    """The iceoryx2 node name of `role` in `domain` for this process: `{domain}.{role}-{pid}`."""
    return (
        CONTRACT["node_name_pattern"]
        .replace("{domain}", domain)
        .replace("{role}", role)
        .replace("{pid}", str(os.getpid()))
    )


def service_name(domain: str, topic: str) -> str:
    """The service of `topic` in `domain`, e.g. `biped/plant/state`."""
    return f"{domain}/{TOPICS[topic]['path']}"


def event_service_name(domain: str, topic: str) -> str:
    """The event service that wakes readers of `topic`: `{service}/notify`."""
    return f"{domain}/{TOPICS[topic]['notify_path']}"


def iceoryx2_config() -> Any:
    """iceoryx2's global config with dead-node cleanup on node creation off (`Participant`
    runs it itself), as `ipc::iceoryx2_config`: the default prefix, shared by every
    domain."""
    # Like the Rust side: keep iceoryx2's errors, drop its notice that no config file was
    # found. IOX2_LOG_LEVEL still overrides.
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    config = iox2.config.global_config()  # a copy; the setter below writes into it
    config.global_cfg.node.cleanup_dead_nodes_on_creation = False
    return config


def monotonic_ns() -> int:
    """CLOCK_MONOTONIC in ns: the time base of every `stamp_*_ns` field."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class IpcError(RuntimeError):
    """Opening a service or port failed; the message names the service."""


def _retry_in_flux(what: str, service: str, build: Any) -> Any:
    """Calls `build()`, retrying while iceoryx2 reports a half-created service (two processes
    creating it at the same instant), as the Rust `Participant` does."""
    last: Optional[Exception] = None
    for _ in range(20):
        try:
            return build()
        except (iox2.PublishSubscribeOpenOrCreateError, iox2.EventOpenOrCreateError) as e:
            if "InFlux" in str(e) or "IsBeingCreatedByAnotherInstance" in str(e):
                last = e
                time.sleep(0.005)
                continue
            if "IncompatibleTypes" in str(e):
                raise IpcError(
                    f"service {service!r} exists with a payload incompatible with {what} "
                    f"(IncompatibleTypes): the peer speaks another wire version or layout "
                    f"(ours: version {WIRE_VERSION}); iceoryx2 said: {e}"
                ) from e
            raise IpcError(f"cannot open or create service {service!r} ({what}): {e}") from e
    raise IpcError(f"cannot open or create service {service!r} ({what}): {last}")


class Participant:
    """One process's membership in a domain, like `ipc::Participant`: owns the node and
    every port it hands out, and releases them in `close()`."""

    def __init__(self, domain: str, role: str) -> None:
        self.domain = check_domain(domain)
        self.config = iceoryx2_config()
        self.node_name = node_name(domain, role)
        # Signals: handled by the process itself (Python's `signal` module, see `Node`), not by
        # iceoryx2, so that a flag set by the handler is all the loop has to look at.
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(self.node_name))
            .config(self.config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self.node.try_cleanup_dead_nodes()
        self._ports: list[Any] = []
        self._services: list[Any] = []

    def _pubsub(self, topic: str) -> Any:
        t = TOPICS[topic]
        name = service_name(self.domain, topic)
        msg = MESSAGE_TYPES[t["message"]]
        slice_payload = t["payload"] == "u8_slice"
        if slice_payload:
            what = f"u8 slices with header {msg.type_name()!r}"  # type: ignore[attr-defined]
        else:
            what = f"{msg.type_name()!r} ({ctypes.sizeof(msg)} bytes)"  # type: ignore[attr-defined]

        def build() -> Any:
            b = self.node.service_builder(iox2.ServiceName.new(name))
            if slice_payload:
                b = b.publish_subscribe(iox2.Slice[ctypes.c_uint8]).user_header(msg)
            else:
                b = b.publish_subscribe(msg)
            return (
                b.history_size(t["history"])
                .subscriber_max_buffer_size(t["buffer"])
                .subscriber_max_borrowed_samples(t["max_borrowed_samples"])
                .max_publishers(t["max_publishers"])
                .max_subscribers(t["max_subscribers"])
                .max_nodes(t["max_nodes"])
                .enable_safe_overflow(True)
                .open_or_create()
            )

        service = _retry_in_flux(what, name, build)
        self._services.append(service)
        return service

    def _event(self, topic: str) -> Any:
        n = TOPICS[topic]["notify"]
        name = event_service_name(self.domain, topic)

        def build() -> Any:
            # Every setting of the contract's `notify`, so that whichever process creates the
            # event service first creates the same one.
            b = (
                self.node.service_builder(iox2.ServiceName.new(name))
                .event()
                .max_notifiers(n["max_notifiers"])
                .max_listeners(n["max_listeners"])
                .max_nodes(n["max_nodes"])
                .event_id_max_value(n["event_id_max_value"])
            )
            for event in ("notifier_created_event", "notifier_dropped_event", "notifier_dead_event"):
                if n[event] is None:
                    b = getattr(b, f"disable_{event}")()
                else:
                    b = getattr(b, event)(iox2.EventId.new(n[event]))
            if n["deadline_ns"] is None:
                b = b.disable_deadline()
            else:
                b = b.deadline(iox2.Duration.from_nanos(n["deadline_ns"]))
            return b.open_or_create()

        service = _retry_in_flux("an event service", name, build)
        self._services.append(service)
        return service

    def _port(self, port: Any) -> Any:
        self._ports.append(port)
        return port

    def publisher(self, topic: str) -> "Publisher":
        """A publisher on a fixed-size `topic` with the notifier of its event service."""
        service = self._pubsub(topic)
        publisher = self._port(service.publisher_builder().create())
        event_id = iox2.EventId.new(TOPICS[topic]["notify"]["event_id"])
        notifier = self._port(
            self._event(topic).notifier_builder().default_event_id(event_id).create()
        )
        return Publisher(MESSAGE_TYPES[TOPICS[topic]["message"]], publisher, notifier)

    def subscriber(self, topic: str) -> Any:
        """A subscriber on `topic` with the topic's buffer size."""
        service = self._pubsub(topic)
        return self._port(service.subscriber_builder().buffer_size(TOPICS[topic]["buffer"]).create())

    def listener(self, topic: str) -> Any:
        """A listener on the event service of `topic`, woken by the publisher's notify."""
        return self._port(self._event(topic).listener_builder().create())

    def close(self) -> None:
        """Drops every port, then the node."""
        for port in reversed(self._ports):
            port.delete()
        self._ports.clear()
        self._services.clear()
        if self.node is not None:
            # The Python Node has no delete(): dropping the last reference drops it (CPython
            # frees it at once; every port and service that kept it alive is gone by now).
            self.node = None
            gc.collect()


class Publisher:
    """Publishes one message type: loan, copy in, stamp, send, notify."""

    def __init__(self, payload: Type[ctypes.Structure], publisher: Any, notifier: Any) -> None:
        self._size = ctypes.sizeof(payload)
        self._publisher = publisher
        self._notifier = notifier

    def publish(self, msg: Any, notify: bool = True) -> None:
        """Writes `msg` into a shared-memory sample, stamps `stamp_publish_ns` right before
        sending, sends and (unless `notify` is false) notifies blocked readers."""
        sample = self._publisher.loan_uninit()
        msg.stamp_publish_ns = monotonic_ns()
        ctypes.memmove(sample.payload_ptr, ctypes.addressof(msg), self._size)
        sample.assume_init().send()
        if notify:
            self._notifier.notify()

    def update_connections(self) -> None:
        """Connects subscribers that joined since the last send."""
        self._publisher.update_connections()


class Input:
    """A subscriber with its event listener: what `Node.next` waits on. Fixed-size messages
    are copied out (and the sample released) at once; camera frames stay in shared memory as
    `Frame`s until released."""

    def __init__(self, topic: str, subscriber: Any, listener: Any, spin_ns: int) -> None:
        t = TOPICS[topic]
        self.topic = topic
        self.frames = t["payload"] == "u8_slice"
        self.message = MESSAGE_TYPES[t["message"]]
        self.publisher_role: str = t["publisher"]
        self._sub = subscriber
        self._listener = listener
        self._spin_ns = spin_ns

    def try_receive(self) -> Any:
        """The oldest unread item, or None."""
        sample = self._sub.receive()
        if sample is None:
            return None
        if self.frames:
            return Frame(sample)
        msg = self.message()
        ctypes.memmove(ctypes.addressof(msg), sample.payload_ptr, ctypes.sizeof(msg))
        sample.delete()
        return msg

    def newest_within(self, timeout_s: float) -> Any:
        """The next item within `timeout_s`, drained to the newest; None on timeout. Spins
        `spin_ns`, then sleeps on the topic's event (no lost wake-up: a notify between the
        receive and the wait is still pending)."""
        t0 = monotonic_ns()
        deadline = t0 + int(timeout_s * 1e9)
        item = self.try_receive()
        while item is None:
            now = monotonic_ns()
            if now >= deadline:
                return None
            if now - t0 >= self._spin_ns:
                try:
                    self._listener.timed_wait(iox2.Duration.from_nanos(deadline - now))
                except iox2.ListenerWaitError:
                    return None  # interrupted by a signal: the caller's loop decides
            item = self.try_receive()
        while True:
            newer = self.try_receive()
            if newer is None:
                return item
            if isinstance(item, Frame):
                item.release()
            item = newer


class Frame:
    """A camera frame held in shared memory: its header and a zero-copy numpy view of the
    pixels (height x width x 3, uint8), valid until `release()`."""

    def __init__(self, sample: Any) -> None:
        self._sample = sample
        self.header = sample.user_header().contents

    def pixels(self) -> Any:
        """The pixels as a numpy array over the shared memory itself (no copy)."""
        import numpy as np

        h = self.header
        view = self._sample.payload().as_memory_view()
        rows = np.frombuffer(view, dtype=np.uint8).reshape(h.height, h.stride)
        return rows[:, : 3 * h.width].reshape(h.height, h.width, 3)

    def address(self) -> int:
        """Where the pixels are: the shared-memory address of the first byte."""
        return int(self._sample.payload().as_ptr())

    def release(self) -> None:
        """Returns the sample to the publisher."""
        if self._sample is not None:
            self._sample.delete()
            self._sample = None


class Timings:
    """Latency samples by hop name, summarised like `ipc::timing` (µs percentiles)."""

    def __init__(self) -> None:
        self.samples: dict[str, list[int]] = {}

    def record(self, name: str, ns: int) -> None:
        self.samples.setdefault(name, []).append(max(ns, 1))

    def summaries(self) -> dict[str, dict[str, float]]:
        out = {}
        for name, v in sorted(self.samples.items()):
            s = sorted(v)
            q = lambda p: s[min(len(s) - 1, int(round(p * (len(s) - 1))))] / 1e3  # noqa: E731
            out[name] = {
                "count": len(s),
                "p50_us": q(0.5),
                "p90_us": q(0.9),
                "p99_us": q(0.99),
                "p999_us": q(0.999),
                "max_us": s[-1] / 1e3,
            }
        return out

    def table(self) -> str:
        lines = [f"{'µs':<34} {'count':>9} {'p50':>10} {'p90':>10} {'p99':>10} {'max':>10}"]
        for name, s in self.summaries().items():
            lines.append(
                f"{name:<34} {s['count']:>9} {s['p50_us']:>10.2f} {s['p90_us']:>10.2f} "
                f"{s['p99_us']:>10.2f} {s['max_us']:>10.2f}"
            )
        return "\n".join(lines)


class Node:
    """The node runtime of `ipc::node` for Python: join a domain, open inputs and outputs,
    `next(input)` for the newest input (None on SIGINT/SIGTERM), `hop` to time each hop, and a
    note every 2 s while waiting that names the service and the process that publishes it."""

    SLICE_S = 0.1
    NOTE_EVERY_S = 2.0

    def __init__(self, domain: str, role: str, spin_us: float = 20.0) -> None:
        self.role = role
        self.part = Participant(domain, role)
        self.timings = Timings()
        self._spin_ns = int(spin_us * 1000)
        self._stop = False
        self._last_note = time.monotonic()
        for s in (signal.SIGTERM, signal.SIGINT):
            signal.signal(s, self._on_signal)

    def _on_signal(self, _signum: int, _frame: object) -> None:
        self._stop = True

    @property
    def stop_requested(self) -> bool:
        return self._stop

    def input(self, topic: str) -> Input:
        return Input(topic, self.part.subscriber(topic), self.part.listener(topic), self._spin_ns)

    def output(self, topic: str) -> Publisher:
        return self.part.publisher(topic)

    def next(self, inp: Input) -> Any:
        """The newest item of `inp`, waiting as long as it takes; None on a signal."""
        while not self._stop:
            item = inp.newest_within(self.SLICE_S)
            if item is not None:
                return item
            if time.monotonic() - self._last_note >= self.NOTE_EVERY_S:
                print(
                    f"{self.role}: waiting for the {inp.publisher_role} on "
                    f"{service_name(self.part.domain, inp.topic)}",
                    file=sys.stderr,
                    flush=True,
                )
                self._last_note = time.monotonic()
        return None

    def hop(self, name: str, from_ns: int, to_ns: int) -> None:
        self.timings.record(name, to_ns - from_ns)

    def close(self) -> None:
        self.part.close()


def contract(domain: str) -> dict[str, Any]:
    """What this module made of the contract, for `domain`: the layouts ctypes gives the
    message types, and per topic the service names and settings; plus the node name.
    A Rust test compares it with the Rust side."""
    check_domain(domain)
    return {
        "version": WIRE_VERSION,
        "messages": {
            name: {
                "type_name": t.type_name(),  # type: ignore[attr-defined]
                "size": ctypes.sizeof(t),
                "align": ctypes.alignment(t),
                "offsets": {f: getattr(t, f).offset for f, _ in t._fields_},
            }
            for name, t in MESSAGE_TYPES.items()
        },
        "node_name_pattern": CONTRACT["node_name_pattern"],
        "node_name": node_name(domain, "py"),
        "topics": {
            topic: {
                "service": service_name(domain, topic),
                "event_service": event_service_name(domain, topic),
                **{k: t[k] for k in ("message", "payload", "history", "buffer", "max_publishers", "max_subscribers", "max_nodes", "max_borrowed_samples", "notify")},
            }
            for topic, t in TOPICS.items()
        },
    }


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--contract":
        print(json.dumps(contract(sys.argv[2]), indent=1))
    else:
        print("usage: python biped_ipc.py --contract DOMAIN   (prints the wire contract as JSON)")
        sys.exit(2)
