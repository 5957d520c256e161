"""The biped wire contract for Python peers, over iceoryx2's Python package (PyPI `iceoryx2`).

This module is the Python mirror of `common/src/msg.rs` (the message layouts and type names),
`common/src/service.rs` (service names, the `--domain` run prefix) and `common/src/ipc.rs`
(the service settings, called Qos there, and the iceoryx2 config). A Python process that
talks to the Rust plant, vision or controller must agree with them on all of these, or
iceoryx2 either refuses the connection or, worse, connects nothing:

- **type name, size and alignment** of the payload: iceoryx2 compares them when a process
  opens a service; a mismatch fails with `IncompatibleTypes`. The type name is what the
  Rust side declares with `#[type_name("biped::PlantState")]`; iceoryx2's Python package
  takes it from a `type_name()` static method of the `ctypes.Structure`.
- **service settings** (history, subscriber buffer, max publishers / subscribers / nodes,
  safe overflow): opening requires the existing service to offer at least what is asked
  for; asking for less or more than the Rust table gives `IncompatibleSettings`-type errors
  or a service that behaves differently depending on who created it.
- **the iceoryx2 config prefix** `biped_{domain}_`: it is part of every file name iceoryx2
  creates. A peer with another prefix (e.g. iceoryx2's default) does not fail, it silently
  opens its *own* services that nobody else publishes to.

Layouts are checked at import (sizes and every field offset against the values of the Rust
`#[repr(C)]` structs). `python biped_ipc.py --contract DOMAIN` prints the whole contract as
JSON (layouts, type names, service names, service settings, prefix), which the Rust test
`tests/tests/python_controller.rs` compares with `core::mem::offset_of!`, `Qos::of` and
`Domain`: a change on one side only fails that test.
"""

from __future__ import annotations

import ctypes
import gc
import json
import os
import re
import sys
import time
from typing import Any, Optional, Type

import iceoryx2 as iox2

N_JOINTS = 17
NO_SEQ = 2**64 - 1


class StateFlags:
    """Bits of `PlantState.flags` (`common::msg::state_flags`)."""

    FALLEN = 1 << 0
    DIVERGED = 1 << 1
    FALLBACK_ACTIVE = 1 << 2
    TORQUE_REJECTED = 1 << 3
    TORQUE_CLAMPED = 1 << 4
    LOCKSTEP = 1 << 5
    SHUTDOWN = 1 << 31


class TorqueFlags:
    """Bits of `TorqueCmd.flags` (`common::msg::torque_flags`)."""

    POSTURE_HOLD = 1 << 0
    SATURATED = 1 << 1
    SHUTDOWN = 1 << 31


_F64 = ctypes.c_double
_U64 = ctypes.c_uint64
_U32 = ctypes.c_uint32
_U8 = ctypes.c_uint8
_F32 = ctypes.c_float


class PlantState(ctypes.Structure):
    """`common::msg::PlantState`: plant -> controller, vision. 424 bytes, align 8.

    Units and frames as documented in msg.rs: joint arrays in the paper's numbering
    (joint i at index i - 1), rad and rad/s; stamps CLOCK_MONOTONIC ns; `support` 0 right,
    1 left.
    """

    _fields_ = [
        ("seq", _U64),
        ("t_sim", _F64),
        ("stamp_publish_ns", _U64),
        ("q", _F64 * N_JOINTS),
        ("qd", _F64 * N_JOINTS),
        ("base", _F64 * 2),
        ("base_vel", _F64 * 2),
        ("t_switch", _F64),
        ("head_position", _F64 * 3),
        ("head_orientation", _F64 * 4),
        ("torque_seq_applied", _U64),
        ("stamp_torque_applied_ns", _U64),
        ("steps", _U32),
        ("flags", _U32),
        ("support", _U8),
        ("contact_phase", _U8 * 2),
        ("_reserved", _U8 * 5),
    ]

    @staticmethod
    def type_name() -> str:
        """The Rust `#[type_name]`; iceoryx2 compares it when opening the service."""
        return "biped::PlantState"


class TorqueCmd(ctypes.Structure):
    """`common::msg::TorqueCmd`: controller -> plant. 184 bytes, align 8.

    `tau[0]` (joint 1, the unactuated support-foot pivot) must be exactly 0 and every entry
    finite, or the plant rejects the command and applies its fallback.
    """

    _fields_ = [
        ("seq", _U64),
        ("state_seq", _U64),
        ("stamp_state_received_ns", _U64),
        ("stamp_publish_ns", _U64),
        ("compute_ns", _U64),
        ("tau", _F64 * N_JOINTS),
        ("controller_id", _U32),
        ("flags", _U32),
    ]

    @staticmethod
    def type_name() -> str:
        """The Rust `#[type_name]`; iceoryx2 compares it when opening the service."""
        return "biped::TorqueCmd"


class HeadPoseMsg(ctypes.Structure):
    """`common::msg::HeadPoseMsg` (psi): vision -> controller. 160 bytes, align 8.

    `truth_*` are for evaluation only: a controller must never read them.
    """

    _fields_ = [
        ("seq", _U64),
        ("state_seq", _U64),
        ("stamp_capture_ns", _U64),
        ("stamp_publish_ns", _U64),
        ("t_sim_capture", _F64),
        ("position", _F64 * 3),
        ("orientation", _F64 * 4),
        ("truth_position", _F64 * 3),
        ("truth_orientation", _F64 * 4),
        ("quality", _F32),
        ("valid", _U8),
        ("invalid_reason", _U8),
        ("source", _U8),
        ("_reserved", _U8 * 1),
    ]

    @staticmethod
    def type_name() -> str:
        """The Rust `#[type_name]`; iceoryx2 compares it when opening the service."""
        return "biped::HeadPoseMsg"


# Sizes, alignments and field offsets of the Rust structs (common/src/msg.rs, `#[repr(C)]`).
# A ctypes.Structure uses the C layout rules too, so these hold unless a field was changed
# on one side only; then the import fails here instead of the plant reading garbage.
EXPECTED_LAYOUT: dict[str, dict[str, Any]] = {
    "PlantState": {
        "size": 424,
        "align": 8,
        "offsets": {
            "seq": 0, "t_sim": 8, "stamp_publish_ns": 16, "q": 24, "qd": 160,
            "base": 296, "base_vel": 312, "t_switch": 328, "head_position": 336,
            "head_orientation": 360, "torque_seq_applied": 392,
            "stamp_torque_applied_ns": 400, "steps": 408, "flags": 412, "support": 416,
            "contact_phase": 417, "_reserved": 419,
        },
    },
    "TorqueCmd": {
        "size": 184,
        "align": 8,
        "offsets": {
            "seq": 0, "state_seq": 8, "stamp_state_received_ns": 16,
            "stamp_publish_ns": 24, "compute_ns": 32, "tau": 40, "controller_id": 176,
            "flags": 180,
        },
    },
    "HeadPoseMsg": {
        "size": 160,
        "align": 8,
        "offsets": {
            "seq": 0, "state_seq": 8, "stamp_capture_ns": 16, "stamp_publish_ns": 24,
            "t_sim_capture": 32, "position": 40, "orientation": 64, "truth_position": 96,
            "truth_orientation": 120, "quality": 152, "valid": 156, "invalid_reason": 157,
            "source": 158, "_reserved": 159,
        },
    },
}

MESSAGE_TYPES: dict[str, Type[ctypes.Structure]] = {
    "PlantState": PlantState,
    "TorqueCmd": TorqueCmd,
    "HeadPoseMsg": HeadPoseMsg,
}


def layout(t: Type[ctypes.Structure]) -> dict[str, Any]:
    """Size, alignment and field offsets of a ctypes message type."""
    return {
        "type_name": t.type_name(),  # type: ignore[attr-defined]
        "size": ctypes.sizeof(t),
        "align": ctypes.alignment(t),
        "offsets": {name: getattr(t, name).offset for name, _ in t._fields_},
    }


def _check_layouts() -> None:
    for name, t in MESSAGE_TYPES.items():
        got = layout(t)
        want = EXPECTED_LAYOUT[name]
        # Not `assert`: the check must also run under `python -O`.
        for key in ("size", "align", "offsets"):
            if got[key] != want[key]:
                raise ImportError(f"{name}: {key} {got[key]} differs from the Rust layout {want[key]}")


_check_layouts()


# --- Service names and settings (common/src/service.rs, common/src/ipc.rs) -------------------

DEFAULT_DOMAIN = "biped"
DOMAIN_MAX_LEN = 32
_DOMAIN_RE = re.compile(r"^[A-Za-z0-9-]+$")

# Topic -> (service path after the domain, payload type, history size).
TOPICS: dict[str, tuple[str, Type[ctypes.Structure], int]] = {
    "state": ("plant/state", PlantState, 1),
    "torque": ("controller/torque", TorqueCmd, 0),
    "psi": ("vision/psi", HeadPoseMsg, 1),
}

# The rest of `Qos::of` (identical for every topic).
QOS_BUFFER = 4
QOS_MAX_PUBLISHERS = 4
QOS_MAX_SUBSCRIBERS = 8
QOS_MAX_NODES = 16


def check_domain(domain: str) -> str:
    """Validates a run prefix with the rules of `common::service::Domain`."""
    if not domain:
        raise ValueError("the domain (run prefix) must not be empty")
    if len(domain) > DOMAIN_MAX_LEN:
        raise ValueError(
            f"the domain {domain!r} has {len(domain)} characters, at most {DOMAIN_MAX_LEN} are allowed"
        )
    if not _DOMAIN_RE.match(domain):
        raise ValueError(f"the domain {domain!r} may only contain ASCII letters, digits and '-'")
    return domain


def iceoryx2_prefix(domain: str) -> str:
    """`Domain::iceoryx2_prefix`: `biped_{domain}_`."""
    return f"biped_{domain}_"


def service_name(domain: str, topic: str) -> str:
    """`Domain::service_name`, e.g. `biped/plant/state`."""
    return f"{domain}/{TOPICS[topic][0]}"


def event_service_name(domain: str, topic: str) -> str:
    """`Domain::event_service_name`: the topic's name plus `/notify`."""
    return f"{service_name(domain, topic)}/notify"


def iceoryx2_config(domain: str) -> Any:
    """`common::ipc::iceoryx2_config`: the global config with `global.prefix = biped_{domain}_`
    and dead-node cleanup on node creation off (`Participant` runs it itself)."""
    # Like the Rust side: keep iceoryx2's errors, drop its notice that no config file was
    # found (the config is built here on purpose). IOX2_LOG_LEVEL still overrides.
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    config = iox2.config.global_config()  # a copy; the setters below write into it
    config.global_cfg.prefix = iox2.FileName.new(iceoryx2_prefix(domain))
    config.global_cfg.node.cleanup_dead_nodes_on_creation = False
    return config


def monotonic_ns() -> int:
    """CLOCK_MONOTONIC in ns: the time base of every `stamp_*_ns` field."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class IpcError(RuntimeError):
    """Opening a service or port failed; the message names the service."""


def _retry_in_flux(what: str, service: str, build: Any) -> Any:
    """Calls `build()`, retrying while iceoryx2 reports a half-created service (two processes
    creating it at the same instant), like `Participant::pubsub` does."""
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
                    f"service {service!r} exists with a payload type incompatible with {what} "
                    f"(IncompatibleTypes): the peer uses another message layout or type name; "
                    f"iceoryx2 said: {e}"
                ) from e
            raise IpcError(f"cannot open or create service {service!r} ({what}): {e}") from e
    raise IpcError(f"cannot open or create service {service!r} ({what}): {last}")


class Participant:
    """One process's membership in a domain, like `common::ipc::Participant`: owns the node and
    every port it hands out, and releases them (and the domain's persistent node counter if
    it is the last node) in `close()`."""

    def __init__(self, domain: str, role: str) -> None:
        self.domain = check_domain(domain)
        self.config = iceoryx2_config(domain)
        self.node_name = f"{role}-{os.getpid()}"
        # Signals: handled by the process itself (Python's `signal` module), not by iceoryx2,
        # so that a flag set by the handler is all the loop has to look at.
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
        _, payload, history = TOPICS[topic]
        name = service_name(self.domain, topic)
        size, align = ctypes.sizeof(payload), ctypes.alignment(payload)
        what = f"{payload.type_name()!r} ({size} bytes, align {align})"  # type: ignore[attr-defined]
        service = _retry_in_flux(
            what,
            name,
            lambda: self.node.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(payload)
            .history_size(history)
            .subscriber_max_buffer_size(QOS_BUFFER)
            .max_publishers(QOS_MAX_PUBLISHERS)
            .max_subscribers(QOS_MAX_SUBSCRIBERS)
            .max_nodes(QOS_MAX_NODES)
            .enable_safe_overflow(True)
            .open_or_create(),
        )
        self._services.append(service)
        return service

    def _event(self, topic: str) -> Any:
        name = event_service_name(self.domain, topic)
        service = _retry_in_flux(
            "an event service",
            name,
            lambda: self.node.service_builder(iox2.ServiceName.new(name))
            .event()
            .max_notifiers(QOS_MAX_PUBLISHERS)
            .max_listeners(QOS_MAX_SUBSCRIBERS)
            .max_nodes(QOS_MAX_NODES)
            .open_or_create(),
        )
        self._services.append(service)
        return service

    def _port(self, port: Any) -> Any:
        self._ports.append(port)
        return port

    def publisher(self, topic: str) -> "Publisher":
        """A publisher on `topic` with the notifier of its event service (Rust publishers
        notify after every send, so blocked or hybrid readers wake up)."""
        service = self._pubsub(topic)
        publisher = self._port(service.publisher_builder().create())
        notifier = self._port(self._event(topic).notifier_builder().create())
        return Publisher(TOPICS[topic][1], publisher, notifier)

    def subscriber(self, topic: str) -> Any:
        """A subscriber on `topic` with the topic's buffer size."""
        service = self._pubsub(topic)
        return self._port(service.subscriber_builder().buffer_size(QOS_BUFFER).create())

    def listener(self, topic: str) -> Any:
        """A listener on the event service of `topic`, woken by the publisher's notify."""
        return self._port(self._event(topic).listener_builder().create())

    def close(self) -> None:
        """Drops every port, then the node; removes the domain's node counter segment if no
        other node of the domain is left (what `common::ipc::release_domain` does)."""
        for port in reversed(self._ports):
            port.delete()
        self._ports.clear()
        self._services.clear()
        if self.node is not None:
            # The Python Node has no delete(): dropping the last reference drops it (CPython
            # frees it at once; every port and service that kept it alive is gone by now).
            self.node = None
            gc.collect()
            release_domain(self.config, self.domain)


def release_domain(config: Any, domain: str) -> bool:
    """iceoryx2 keeps one persistent segment per prefix, `{prefix}node.{version}.global_mgmt`
    in /dev/shm, and never removes it. The Rust side removes it when the last node of a domain
    leaves; a Python peer may be that last node, so it does the same: dead nodes are cleaned
    first, and only if no node is left is the file removed. The Python package has no call for
    it, so the file is unlinked by name (it is a POSIX shared-memory object)."""
    others = 0
    for state in iox2.Node.list(iox2.ServiceType.Ipc, config):
        if isinstance(state, iox2.NodeState.Dead):
            try:
                state[0].try_remove_stale_resources()
            except Exception:  # noqa: BLE001 - another process may be cleaning it
                others += 1
        else:
            others += 1
    if others:
        return False
    removed = False
    prefix = iceoryx2_prefix(domain)
    for entry in os.listdir("/dev/shm"):
        if entry.startswith(prefix) and entry.endswith(".global_mgmt"):
            try:
                os.unlink(os.path.join("/dev/shm", entry))
                removed = True
            except FileNotFoundError:
                pass
    return removed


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


def receive_into(subscriber: Any, buf: ctypes.Structure) -> bool:
    """Copies the oldest unread sample into `buf` and releases it at once; False if none."""
    sample = subscriber.receive()
    if sample is None:
        return False
    ctypes.memmove(ctypes.addressof(buf), sample.payload_ptr, ctypes.sizeof(buf))
    sample.delete()
    return True


def contract(domain: str) -> dict[str, Any]:
    """Everything a peer must agree on, for `domain`: message layouts, and per topic the
    service and event service names and the service settings; plus the iceoryx2 prefix."""
    check_domain(domain)
    return {
        "messages": {name: layout(t) for name, t in MESSAGE_TYPES.items()},
        "prefix": iceoryx2_prefix(domain),
        "topics": {
            topic: {
                "service": service_name(domain, topic),
                "event_service": event_service_name(domain, topic),
                "type_name": payload.type_name(),  # type: ignore[attr-defined]
                "history": history,
                "buffer": QOS_BUFFER,
                "max_publishers": QOS_MAX_PUBLISHERS,
                "max_subscribers": QOS_MAX_SUBSCRIBERS,
                "max_nodes": QOS_MAX_NODES,
            }
            for topic, (_, payload, history) in TOPICS.items()
        },
    }


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--contract":
        print(json.dumps(contract(sys.argv[2]), indent=1))
    else:
        print("usage: python biped_ipc.py --contract DOMAIN   (prints the wire contract as JSON)")
        sys.exit(2)
