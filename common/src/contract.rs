//! The wire contract as data: every message's layout (fields, types, offsets, units), every
//! topic's service name and settings, the flag bits and enum codes, and the wire version —
//! one machine-readable description from which other languages' mirrors are made.
//!
//! The messages are declared once, with [`wire_message!`](crate::wire_message), which
//! emits the `#[repr(C)]` struct *and* its [`Described`] field table from the same tokens,
//! so the description cannot drift from the code; each topic is one entry of the table
//! [`Topic::spec`] (service name, payload, publisher, [`Qos`], [`NotifyQos`]), which the
//! transport (`ipc`) opens its services from. `biped contract` prints the whole
//! [`Contract`] ([`contract`]: the messages, the topics, the constants and the joint map) as JSON
//! (the Python mirror `examples/python/wire.json` is that output, loaded by
//! `biped_ipc.py` at import) and as a C header ([`c_header`]); a test checks both files
//! against the code.

use serde::Serialize;

/// The version of the wire contract. It is part of every message's type name
/// (`biped::v2::PlantState`, …), which iceoryx2 compares when a process opens a service:
/// a peer built against another version fails to connect with `IncompatibleTypes`, and
/// the `ipc` crate names both types in the error. Bump it with any change of a message's
/// fields or of their meaning.
pub const WIRE_VERSION: u32 = crate::__wire_version!();

/// A scalar type that may appear on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scalar {
    /// `u8` / `uint8_t` / `ctypes.c_uint8`.
    U8,
    /// `u32`.
    U32,
    /// `u64`.
    U64,
    /// `f32`.
    F32,
    /// `f64`.
    F64,
}

impl Scalar {
    /// Size in bytes (also the alignment).
    pub fn size(self) -> usize {
        match self {
            Scalar::U8 => 1,
            Scalar::U32 | Scalar::F32 => 4,
            Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// The C type.
    pub fn c_type(self) -> &'static str {
        match self {
            Scalar::U8 => "uint8_t",
            Scalar::U32 => "uint32_t",
            Scalar::U64 => "uint64_t",
            Scalar::F32 => "float",
            Scalar::F64 => "double",
        }
    }
}

/// A field type of a wire message: a scalar or a fixed array of scalars.
pub trait WireType {
    /// The element type.
    const SCALAR: Scalar;
    /// Elements: 1 for a scalar, N for `[T; N]`.
    const COUNT: usize;
}

macro_rules! scalar {
    ($t:ty, $s:ident) => {
        impl WireType for $t {
            const SCALAR: Scalar = Scalar::$s;
            const COUNT: usize = 1;
        }
    };
}
scalar!(u8, U8);
scalar!(u32, U32);
scalar!(u64, U64);
scalar!(f32, F32);
scalar!(f64, F64);

impl<T: WireType, const N: usize> WireType for [T; N] {
    const SCALAR: Scalar = T::SCALAR;
    const COUNT: usize = N * T::COUNT;
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Field {
    /// Field name, as in Rust.
    pub name: &'static str,
    /// Element type.
    #[serde(rename = "type")]
    pub scalar: Scalar,
    /// Elements (1 for a scalar).
    pub count: usize,
    /// Byte offset in the message.
    pub offset: usize,
    /// The Rust doc comment: meaning, unit and frame.
    pub doc: String,
}

/// A message type whose layout is described ([`wire_message!`](crate::wire_message)).
pub trait Described {
    /// The iceoryx2 type name, with the wire version.
    const TYPE_NAME: &'static str;
    /// The type's doc comment.
    const DOC: &'static str;
    /// The fields in declaration (= memory) order.
    fn fields() -> Vec<Field>;
}

/// A message's bytes as they lie in shared memory (and in the MCAP logs).
pub fn as_bytes<M: Described + Copy>(m: &M) -> &[u8] {
    // SAFETY: every `wire_message!` type is `#[repr(C)]` of integers and floats with explicit
    // padding fields (a test per type checks that the fields tile it), so all its bytes are
    // initialised.
    unsafe { core::slice::from_raw_parts((m as *const M).cast::<u8>(), core::mem::size_of::<M>()) }
}

/// The message whose bytes are `bytes`, or `None` if the length is not the type's. Every bit
/// pattern is a valid value of a wire message (integers and floats only); whether it is in
/// contract is each type's `validate`'s business.
pub fn from_bytes<M: Described + Copy + Default>(bytes: &[u8]) -> Option<M> {
    if bytes.len() != core::mem::size_of::<M>() {
        return None;
    }
    let mut m = M::default();
    // SAFETY: as in `as_bytes`; the lengths are equal and the regions distinct.
    unsafe {
        core::ptr::copy_nonoverlapping(bytes.as_ptr(), (&mut m as *mut M).cast::<u8>(), bytes.len())
    };
    Some(m)
}

/// The layout of one message type.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct MessageSpec {
    /// The iceoryx2 type name (`biped::v2::PlantState`).
    pub type_name: &'static str,
    /// Size in bytes.
    pub size: usize,
    /// Alignment in bytes.
    pub align: usize,
    /// What it is.
    pub doc: String,
    /// Its fields.
    pub fields: Vec<Field>,
}

/// The spec of `M`.
pub fn spec<M: Described>() -> MessageSpec {
    MessageSpec {
        type_name: M::TYPE_NAME,
        size: core::mem::size_of::<M>(),
        align: core::mem::align_of::<M>(),
        doc: clean_doc(M::DOC),
        fields: M::fields(),
    }
}

/// Joins doc-comment lines (each with its leading space) into one paragraph per blank line.
pub fn clean_doc(doc: &str) -> String {
    let mut out = String::new();
    for line in doc.lines() {
        let l = line.trim();
        if l.is_empty() {
            if !out.ends_with("\n\n") && !out.is_empty() {
                out.push_str("\n\n");
            }
        } else {
            if !(out.is_empty() || out.ends_with('\n')) {
                out.push(' ');
            }
            out.push_str(l);
        }
    }
    out.trim().to_owned()
}

/// The wire version as a literal, for `concat!` (the type names): [`WIRE_VERSION`] is this.
#[doc(hidden)]
#[macro_export]
macro_rules! __wire_version {
    () => {
        2
    };
}

/// Declares a wire message: a `#[repr(C)]`, `Copy`, `Default` struct, its [`Described`] field
/// table and its versioned type name `biped::v{WIRE_VERSION}::{Name}`, from one declaration.
/// Every field must be public, documented (meaning, unit, frame) and of a [`WireType`].
///
/// - `#[wire_name(Name)]` (optional) names the type on the wire when it is not the struct's
///   name (log records: `biped::v2::PlantLog` is `plant::wire::LogRecord`).
/// - `#[topic(Variant)]` (optional) puts the message on that [`Topic`] of the table: it then
///   implements [`OnTopic`] (its `seq` and the publish stamp the sender fills, so the struct
///   must have the fields `seq: u64` and `stamp_publish_ns: u64`), and a compile-time check
///   makes sure the table's entry names this message.
///
/// With this crate's feature `iceoryx2` (which the crates that send messages over shared
/// memory enable), the struct also implements iceoryx2's `ZeroCopySend` under its type name,
/// the name iceoryx2 compares when a port opens a service (every field is checked to be
/// `ZeroCopySend` at compile time). The declaring crate needs no iceoryx2 of its own.
#[macro_export]
macro_rules! wire_message {
    (
        $(#[doc = $doc:literal])*
        $(#[wire_name($wn:ident)])?
        $(#[topic($topic:ident)])?
        pub struct $name:ident {
            $( $(#[doc = $fdoc:literal])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name {
            $( $(#[doc = $fdoc])* pub $field: $ty ),*
        }

        impl $crate::contract::Described for $name {
            const TYPE_NAME: &'static str = concat!(
                "biped::v",
                $crate::__wire_version!(),
                "::",
                $crate::__wire_name!($($wn)? ; $name)
            );
            const DOC: &'static str = concat!($($doc, "\n"),*);
            fn fields() -> Vec<$crate::contract::Field> {
                vec![$(
                    $crate::contract::Field {
                        name: stringify!($field),
                        scalar: <$ty as $crate::contract::WireType>::SCALAR,
                        count: <$ty as $crate::contract::WireType>::COUNT,
                        offset: core::mem::offset_of!($name, $field),
                        doc: $crate::contract::clean_doc(concat!($($fdoc, "\n"),*)),
                    }
                ),*]
            }
        }

        $crate::__zero_copy_send!($name; $($ty),*);

        $(
            impl $crate::contract::OnTopic for $name {
                const TOPIC: $crate::contract::Topic = $crate::contract::Topic::$topic;
                fn seq(&self) -> u64 {
                    self.seq
                }
                fn set_stamp_publish_ns(&mut self, ns: u64) {
                    self.stamp_publish_ns = ns;
                }
            }
            const _: () = assert!(
                $crate::contract::names_message(
                    <$name as $crate::contract::Described>::TYPE_NAME,
                    $crate::contract::Topic::$topic.spec().message,
                ),
                concat!("the topic table's entry ", stringify!($topic), " does not carry ", stringify!($name))
            );
        )?
    };
}

/// The wire name of a [`wire_message!`](crate::wire_message): its `wire_name`, else the
/// struct's name.
#[doc(hidden)]
#[macro_export]
macro_rules! __wire_name {
    (; $name:ident) => {
        stringify!($name)
    };
    ($wn:ident ; $name:ident) => {
        stringify!($wn)
    };
}

/// iceoryx2's `ZeroCopySend` for a [`wire_message!`](crate::wire_message) struct (feature
/// `iceoryx2` on), under its [`Described::TYPE_NAME`].
#[cfg(feature = "iceoryx2")]
#[doc(hidden)]
#[macro_export]
macro_rules! __zero_copy_send {
    ($name:ident; $($ty:ty),*) => {
        // SAFETY: the struct is `#[repr(C)]` of fixed arrays of integers and floats (each
        // field checked below to be `ZeroCopySend`), with no pointers: valid in any process.
        unsafe impl $crate::__iceoryx2::prelude::ZeroCopySend for $name {
            unsafe fn type_name() -> &'static str {
                <$name as $crate::contract::Described>::TYPE_NAME
            }
        }
        const _: fn() = || {
            fn zero_copy_send<T: $crate::__iceoryx2::prelude::ZeroCopySend>() {}
            $(zero_copy_send::<$ty>();)*
        };
    };
}

/// Nothing (feature `iceoryx2` off).
#[cfg(not(feature = "iceoryx2"))]
#[doc(hidden)]
#[macro_export]
macro_rules! __zero_copy_send {
    ($name:ident; $($ty:ty),*) => {};
}

/// Whether the type name `type_name` (`biped::v2::PlantState`) is that of the message named
/// `message` (`PlantState`), in a `const` context (the topic check of
/// [`wire_message!`](crate::wire_message)).
pub const fn names_message(type_name: &str, message: &str) -> bool {
    let (t, m) = (type_name.as_bytes(), message.as_bytes());
    if t.len() < m.len() + 2 {
        return false;
    }
    let start = t.len() - m.len();
    if t[start - 1] != b':' || t[start - 2] != b':' {
        return false;
    }
    let mut i = 0;
    while i < m.len() {
        if t[start + i] != m[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// A message that travels on a [`Topic`] (declared with `#[topic(…)]` in
/// [`wire_message!`](crate::wire_message)).
pub trait OnTopic {
    /// The topic this type travels on (for a byte-slice topic, the type of its user header).
    const TOPIC: Topic;
    /// The message's sequence number.
    fn seq(&self) -> u64;
    /// Writes the publish stamp (`CLOCK_MONOTONIC` ns), which the sender fills just before
    /// sending.
    fn set_stamp_publish_ns(&mut self, ns: u64);
}

/// The settings of a topic's publish-subscribe service. Both ends use the same values
/// (creating the service) or require at least them (opening it); see the `ipc` crate's
/// documentation for the reasons.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Qos {
    /// Samples kept for late-joining subscribers.
    pub history: usize,
    /// Largest subscriber buffer the service supports (and the one a subscriber requests),
    /// samples.
    pub buffer: usize,
    /// Publishers per service.
    pub max_publishers: usize,
    /// Subscribers per service.
    pub max_subscribers: usize,
    /// Nodes (processes) per service.
    pub max_nodes: usize,
    /// Samples a subscriber may hold at once (camera frames read in place; fixed messages are
    /// copied out at once).
    pub max_borrowed_samples: usize,
}

impl Qos {
    /// The settings of `topic` (its entry of the table).
    pub const fn of(topic: Topic) -> Qos {
        topic.spec().qos
    }

    /// State, ψ and truth: the newest sample for a late joiner (history 1), a buffer of 4.
    pub const LATEST: Qos = Qos {
        history: 1,
        buffer: 4,
        max_publishers: 4,
        max_subscribers: 8,
        max_nodes: 16,
        max_borrowed_samples: 2,
    };
    /// Torque: no history (a torque answers one state; a stale one is worthless).
    pub const ANSWER: Qos = Qos {
        history: 0,
        ..Qos::LATEST
    };
    /// Camera frames (230 kB each): buffer 2, history 1, 2 frames held in place at once.
    pub const FRAMES: Qos = Qos {
        buffer: 2,
        max_borrowed_samples: 2,
        ..Qos::LATEST
    };
}

/// The settings of a topic's event service `{service}/notify`, which wakes blocked readers.
/// Whichever process opens it first creates it with these, so a peer in another language must
/// set every one of them (iceoryx2's defaults for the rest may differ from build to build):
/// a peer that requires other values is refused with a message naming the setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct NotifyQos {
    /// Notifiers per service: the topic's `max_publishers`.
    pub max_notifiers: usize,
    /// Listeners per service: the topic's `max_subscribers`.
    pub max_listeners: usize,
    /// Nodes per service: the topic's `max_nodes`.
    pub max_nodes: usize,
    /// Largest event id the service carries.
    pub event_id_max_value: usize,
    /// The event id a publisher notifies after each send (its notifier's default event id);
    /// readers wake on any id.
    pub event_id: usize,
    /// The event iceoryx2 emits when a notifier is created: none (`null`).
    pub notifier_created_event: Option<usize>,
    /// The event iceoryx2 emits when a notifier is dropped: none (`null`).
    pub notifier_dropped_event: Option<usize>,
    /// The event iceoryx2 emits when a notifier's process dies: none (`null`).
    pub notifier_dead_event: Option<usize>,
    /// Deadline between notifications, ns: none (`null`; the plant's own timeouts watch its
    /// peers).
    pub deadline_ns: Option<u64>,
}

impl NotifyQos {
    /// The event service settings of a topic of `qos`.
    pub const fn of(qos: &Qos) -> NotifyQos {
        NotifyQos {
            max_notifiers: qos.max_publishers,
            max_listeners: qos.max_subscribers,
            max_nodes: qos.max_nodes,
            event_id_max_value: 255,
            event_id: 0,
            notifier_created_event: None,
            notifier_dropped_event: None,
            notifier_dead_event: None,
            deadline_ns: None,
        }
    }
}

/// How a topic's payload is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Payload {
    /// One fixed-size message.
    Fixed,
    /// A byte slice (camera pixels) with the message as its iceoryx2 user header.
    U8Slice,
}

/// One topic of the contract: its service, payload and settings (an entry of the table
/// [`Topic::spec`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TopicSpec {
    /// Short name, the key of [`Contract::topics`] (`state`, `torque`, `psi`, `image`,
    /// `truth`).
    #[serde(skip)]
    pub short: &'static str,
    /// Service name after the domain (`plant/state`); the full name is `{domain}/{path}`.
    pub path: &'static str,
    /// The payload's message name (a key of [`Contract::messages`]); for a slice topic, the
    /// user header's.
    pub message: &'static str,
    /// Payload: `"fixed"` (one message) or `"u8_slice"` (the message is the user header, the
    /// payload a byte slice).
    pub payload: Payload,
    /// Which process publishes it (for "waiting for …" messages).
    pub publisher: &'static str,
    /// The publish-subscribe service's settings (safe overflow always on).
    #[serde(flatten)]
    pub qos: Qos,
    /// The event service that wakes blocked readers: `{domain}/{notify_path}`. A publisher
    /// notifies it (event id `notify.event_id`) after every sample; a reader that sleeps on
    /// it must, so must a writer.
    pub notify_path: &'static str,
    /// The event service's settings.
    pub notify: NotifyQos,
}

/// Declares the topic table: the [`Topic`] enum and each topic's [`TopicSpec`], one entry
/// per topic.
macro_rules! topics {
    ($(
        $(#[doc = $doc:literal])*
        $variant:ident {
            short: $short:literal,
            path: $path:literal,
            message: $message:literal,
            payload: $payload:ident,
            publisher: $publisher:literal,
            qos: $qos:expr $(,)?
        }
    ),* $(,)?) => {
        /// The publish-subscribe topics of the system, named by what they carry; each one's
        /// service name, payload and settings are its entry of the table ([`Topic::spec`]).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Topic {
            $( $(#[doc = $doc])* $variant ),*
        }

        impl Topic {
            /// All topics, for listing, cleanup and the contract.
            pub const ALL: [Topic; [$(stringify!($variant)),*].len()] = [$(Topic::$variant),*];

            /// This topic's entry of the table.
            pub const fn spec(self) -> &'static TopicSpec {
                match self {
                    $(Topic::$variant => {
                        const SPEC: TopicSpec = TopicSpec {
                            short: $short,
                            path: $path,
                            message: $message,
                            payload: Payload::$payload,
                            publisher: $publisher,
                            qos: $qos,
                            notify_path: concat!($path, "/notify"),
                            notify: NotifyQos::of(&$qos),
                        };
                        &SPEC
                    }),*
                }
            }
        }
    };
}

topics! {
    /// [`crate::msg::PlantState`], plant → controller: what the robot senses.
    PlantState {
        short: "state",
        path: "plant/state",
        message: "PlantState",
        payload: Fixed,
        publisher: "plant",
        qos: Qos::LATEST,
    },
    /// [`crate::msg::TorqueCmd`], controller → plant.
    Torque {
        short: "torque",
        path: "controller/torque",
        message: "TorqueCmd",
        payload: Fixed,
        publisher: "controller",
        qos: Qos::ANSWER,
    },
    /// [`crate::msg::HeadPose`] (ψ), vision (or the plant's motion capture) → controller.
    HeadPose {
        short: "psi",
        path: "vision/psi",
        message: "HeadPose",
        payload: Fixed,
        publisher: "vision",
        qos: Qos::LATEST,
    },
    /// Camera frames ([`crate::msg::FrameHeader`] + RGB8 pixels), plant → vision.
    CameraImage {
        short: "image",
        path: "camera/image",
        message: "FrameHeader",
        payload: U8Slice,
        publisher: "plant",
        qos: Qos::FRAMES,
    },
    /// The simulator's ground truth (`plant::eval::Truth`), plant → statistics and reports
    /// only; never read by the controller or the estimator.
    EvalTruth {
        short: "truth",
        path: "eval/truth",
        message: "Truth",
        payload: Fixed,
        publisher: "plant",
        qos: Qos::LATEST,
    },
}

/// A named constant of the contract (a flag bit or an enum code) and what it means.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Constant {
    /// Its name (lower case).
    pub name: String,
    /// Its value.
    pub value: u64,
    /// What it means, and what a peer must do about it (empty for enum codes, whose meaning
    /// is the field's doc).
    #[serde(skip_serializing_if = "String::is_empty")]
    pub doc: String,
}

/// One joint of the wire's `[f64; 17]` arrays, for one supporting foot: which physical joint
/// index `index` is while that foot supports, and its limits as numbered then.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointSpec {
    /// 0-based index in `q`, `qd` and `tau` (paper joint `index + 1`).
    pub index: usize,
    /// The paper's name, `joint1` .. `joint17`.
    pub name: String,
    /// Its role in the support chain (`support_ankle`, …; [`crate::joints::ROLES`]).
    pub role: &'static str,
    /// The link the joint hangs from in the support chain (`ground` for joint 1: the foot's
    /// pitch about its contact edge).
    pub parent_link: String,
    /// The link it moves: with `parent_link`, the physical joint.
    pub child_link: String,
    /// Lower angle limit, rad, in this support's numbering (a joint whose sign flips at a
    /// support switch has its limits negated and swapped).
    pub lower: f64,
    /// Upper angle limit, rad, in this support's numbering.
    pub upper: f64,
    /// The plant clamps the commanded torque to ±this, N·m (`TORQUE_CLAMPED`); 0 for joint 1,
    /// which is unactuated (its torque must be exactly 0).
    pub torque_limit: f64,
}

/// The joint map: the wire's joint indices follow the support chain (from the supporting foot
/// up), so the physical joint at an index depends on which foot supports
/// ([`crate::msg::PlantState::support`]); at a support switch the legs swap numbers and the
/// swapped joints change sign ([`crate::joints::swap_leg_roles`], [`crate::joints::LEG_SWAP`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointMap {
    /// How to read it.
    pub doc: &'static str,
    /// `[old index, new index]` pairs of a support switch; the value moves and its sign flips.
    pub leg_swap: Vec<[usize; 2]>,
    /// The joints while the right foot supports (`support` = 0), by index.
    pub right_support: Vec<JointSpec>,
    /// The joints while the left foot supports (`support` = 1), by index.
    pub left_support: Vec<JointSpec>,
}

/// Everything a peer in another language must agree on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contract {
    /// [`WIRE_VERSION`].
    pub version: u32,
    /// The iceoryx2 node name of a process: `{domain}.{role}-{pid}` (the domain is
    /// `[A-Za-z0-9-]`, 1 to 32 characters). Services are `{domain}/{path}`; the iceoryx2
    /// prefix and config are iceoryx2's defaults, which a peer must keep.
    pub node_name_pattern: &'static str,
    /// Message layouts, by name.
    pub messages: std::collections::BTreeMap<&'static str, MessageSpec>,
    /// Topics, by short name: the table [`Topic::spec`].
    pub topics: std::collections::BTreeMap<&'static str, TopicSpec>,
    /// Flag bits and enum codes, by group (`state_flags`, `torque_flags`, …).
    pub constants: std::collections::BTreeMap<&'static str, Vec<Constant>>,
    /// Which physical joint each index is, per supporting foot, with its limits.
    pub joints: JointMap,
}

/// Why a contract cannot be assembled.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ContractError {
    /// A topic's message was not given.
    #[error("topic {topic:?} carries {message}, whose layout was not given")]
    MissingMessage {
        /// The topic's short name.
        topic: &'static str,
        /// Its message's name.
        message: &'static str,
    },
    /// A joint table has not one entry per joint, in index order.
    #[error("the {side}-support joint table has {len} entries, not the 17 joints in order")]
    Joints {
        /// `right` or `left`.
        side: &'static str,
        /// Its length.
        len: usize,
    },
}

/// The name a message is keyed by in [`Contract::messages`]: its type name after the version
/// (`PlantState` of `biped::v2::PlantState`).
pub fn message_key(spec: &MessageSpec) -> &'static str {
    spec.type_name.rsplit("::").next().unwrap_or(spec.type_name)
}

/// The whole contract: the messages of [`crate::msg`] and `extra` (messages declared in
/// other crates, e.g. the plant's evaluation `Truth`), every [`Topic`] of the table, the
/// constants of [`crate::msg::constants`] and the joint map (from the robot's model, which
/// this crate does not read). An error if a topic's message is missing.
pub fn contract(
    extra: impl IntoIterator<Item = MessageSpec>,
    joints: JointMap,
) -> Result<Contract, ContractError> {
    let messages: std::collections::BTreeMap<_, _> = crate::msg::specs()
        .into_iter()
        .chain(extra)
        .map(|m| (message_key(&m), m))
        .collect();
    for t in Topic::ALL {
        let s = t.spec();
        if !messages.contains_key(s.message) {
            return Err(ContractError::MissingMessage {
                topic: s.short,
                message: s.message,
            });
        }
    }
    for (side, table) in [
        ("right", &joints.right_support),
        ("left", &joints.left_support),
    ] {
        if table.len() != crate::N_JOINTS || table.iter().enumerate().any(|(i, j)| j.index != i) {
            return Err(ContractError::Joints {
                side,
                len: table.len(),
            });
        }
    }
    Ok(Contract {
        version: WIRE_VERSION,
        node_name_pattern: "{domain}.{role}-{pid}",
        messages,
        topics: Topic::ALL
            .iter()
            .map(|t| (t.spec().short, *t.spec()))
            .collect(),
        constants: crate::msg::constants(),
        joints,
    })
}

/// A C comment's text: no `*/` inside.
fn c_comment(text: &str) -> String {
    text.replace("*/", "* /")
}

/// The C header of `contract`: the constants as `#define`s with their meaning, each topic's
/// service names and settings (publish-subscribe and notify), the joint map as arrays per
/// supporting foot, and one `struct` per message with `_Static_assert`s on size and every
/// offset.
pub fn c_header(contract: &Contract) -> String {
    use std::fmt::Write as _;
    let mut h = String::new();
    h += "/* The biped wire contract, generated by `biped contract --c-header`; do not edit. */\n";
    h += "#ifndef BIPED_WIRE_H\n#define BIPED_WIRE_H\n#include <stddef.h>\n#include <stdint.h>\n\n";
    let _ = writeln!(h, "#define BIPED_WIRE_VERSION {}\n", contract.version);
    for (group, consts) in &contract.constants {
        for c in consts {
            if !c.doc.is_empty() {
                let _ = writeln!(h, "/* {} */", c_comment(&c.doc));
            }
            let _ = writeln!(
                h,
                "#define BIPED_{}_{} {}u",
                group.to_uppercase(),
                c.name.to_uppercase(),
                c.value
            );
        }
        h += "\n";
    }
    h += "/* Topics: services are \"{domain}/\" + PATH, their event services \"{domain}/\" + \
          NOTIFY_PATH; open both with exactly these settings (safe overflow on; the notify \
          services without notifier created/dropped/dead events and without a deadline). */\n";
    for (short, t) in &contract.topics {
        let p = format!("BIPED_TOPIC_{}", short.to_uppercase());
        let q = &t.qos;
        let n = &t.notify;
        let _ = writeln!(h, "#define {p}_PATH \"{}\"", t.path);
        let _ = writeln!(h, "#define {p}_NOTIFY_PATH \"{}\"", t.notify_path);
        for (k, v) in [
            ("HISTORY", q.history),
            ("BUFFER", q.buffer),
            ("MAX_PUBLISHERS", q.max_publishers),
            ("MAX_SUBSCRIBERS", q.max_subscribers),
            ("MAX_NODES", q.max_nodes),
            ("MAX_BORROWED_SAMPLES", q.max_borrowed_samples),
            ("NOTIFY_MAX_NOTIFIERS", n.max_notifiers),
            ("NOTIFY_MAX_LISTENERS", n.max_listeners),
            ("NOTIFY_MAX_NODES", n.max_nodes),
            ("NOTIFY_EVENT_ID_MAX_VALUE", n.event_id_max_value),
            ("NOTIFY_EVENT_ID", n.event_id),
        ] {
            let _ = writeln!(h, "#define {p}_{k} {v}u");
        }
        h += "\n";
    }
    let _ = writeln!(h, "/* {} */", c_comment(contract.joints.doc));
    let _ = writeln!(h, "#define BIPED_N_JOINTS {}u", crate::N_JOINTS);
    for j in &contract.joints.right_support {
        let _ = writeln!(
            h,
            "#define BIPED_JOINT_{} {}u",
            j.role.to_uppercase(),
            j.index
        );
    }
    for (side, table) in [
        ("right", &contract.joints.right_support),
        ("left", &contract.joints.left_support),
    ] {
        let _ = writeln!(
            h,
            "/* {side} foot supporting: joint i (0-based) moves {} */",
            table
                .iter()
                .map(|j| format!("{}: {} -> {}", j.index, j.parent_link, j.child_link))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let array = |what: &str, unit: &str, v: &dyn Fn(&JointSpec) -> f64| {
            format!(
                "static const double biped_{what}_{side}_support[{}] = {{{}}}; /* {unit} */\n",
                table.len(),
                table
                    .iter()
                    .map(|j| format!("{:?}", v(j)))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        h += &array("lower", "rad", &|j| j.lower);
        h += &array("upper", "rad", &|j| j.upper);
        h += &array("torque_limit", "N*m, the plant clamps to +-this", &|j| {
            j.torque_limit
        });
    }
    h += "\n";
    for (name, m) in &contract.messages {
        let _ = writeln!(
            h,
            "/* {}\n * iceoryx2 type name \"{}\", {} bytes. */",
            c_comment(&m.doc),
            m.type_name,
            m.size
        );
        let _ = writeln!(h, "typedef struct biped_{name} {{");
        for f in &m.fields {
            let dims = if f.count > 1 {
                format!("[{}]", f.count)
            } else {
                String::new()
            };
            let _ = writeln!(
                h,
                "    {} {}{dims}; /* {} */",
                f.scalar.c_type(),
                f.name,
                c_comment(&f.doc)
            );
        }
        let _ = writeln!(h, "}} biped_{name};");
        let _ = writeln!(
            h,
            "_Static_assert(sizeof(biped_{name}) == {}, \"biped_{name} size\");",
            m.size
        );
        for f in &m.fields {
            let _ = writeln!(
                h,
                "_Static_assert(offsetof(biped_{name}, {}) == {}, \"biped_{name}.{}\");",
                f.name, f.offset, f.name
            );
        }
        h += "\n";
    }
    h += "#endif\n";
    h
}

/// The contract as Markdown (`docs/wire.md`): the topics and their settings, the notify
/// services, the constants with their meaning, the joint map and every message's fields, for
/// a reader writing a peer in another language.
pub fn markdown(contract: &Contract) -> String {
    use std::fmt::Write as _;
    let cell = |text: &str| text.replace('|', "\\|").replace('\n', " ");
    let mut m = String::new();
    m += "<!-- Generated by `biped contract --markdown-out docs/wire.md`; do not edit. -->\n";
    let _ = writeln!(m, "# The wire contract, version {}\n", contract.version);
    m += "Every table below is the code's, generated from the declarations in \
          `common/src/msg.rs` and `common/src/contract.rs` (the same data as \
          `examples/python/wire.json` and `examples/c/biped_wire.h`; a test keeps all three \
          current). Node names are `";
    m += contract.node_name_pattern;
    m += "`; service names are `{domain}/` + the path; use iceoryx2's default config and prefix.\n\n";
    m += "## Topics\n\nPublish-subscribe services, safe overflow on. `borrowed` is \
          `max_borrowed_samples`: the samples a subscriber may hold at once.\n\n";
    m += "| topic | path | message | payload | publisher | history | buffer | publishers | subscribers | nodes | borrowed |\n";
    m += "|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (short, t) in &contract.topics {
        let q = &t.qos;
        let payload = match t.payload {
            Payload::Fixed => "fixed",
            Payload::U8Slice => "u8 slice, message as user header",
        };
        let _ = writeln!(
            m,
            "| {short} | `{}` | `{}` | {payload} | {} | {} | {} | {} | {} | {} | {} |",
            t.path,
            contract.messages[t.message].type_name,
            t.publisher,
            q.history,
            q.buffer,
            q.max_publishers,
            q.max_subscribers,
            q.max_nodes,
            q.max_borrowed_samples
        );
    }
    m += "\n## Notify services\n\nEach topic's event service `{domain}/{path}/notify`: a \
          publisher notifies it after every sample with the event id below (its notifier's \
          default); a reader sleeps on it. Whichever process opens it first creates it, so set \
          every one of these settings (iceoryx2 refuses a peer whose requirement differs, with \
          a message naming the setting).\n\n";
    m += "| topic | notifiers | listeners | nodes | event_id_max_value | event id | notifier created / dropped / dead events | deadline |\n";
    m += "|---|---|---|---|---|---|---|---|\n";
    let opt = |v: Option<usize>| v.map_or("none".to_owned(), |v| v.to_string());
    for (short, t) in &contract.topics {
        let n = &t.notify;
        let _ = writeln!(
            m,
            "| {short} | {} | {} | {} | {} | {} | {} / {} / {} | {} |",
            n.max_notifiers,
            n.max_listeners,
            n.max_nodes,
            n.event_id_max_value,
            n.event_id,
            opt(n.notifier_created_event),
            opt(n.notifier_dropped_event),
            opt(n.notifier_dead_event),
            n.deadline_ns
                .map_or("none".to_owned(), |d| format!("{d} ns"))
        );
    }
    m += "\n## Constants\n\n";
    for (group, consts) in &contract.constants {
        let value = |c: &Constant| {
            if c.value > 0xffff && c.value != u64::MAX {
                format!("{:#x}", c.value)
            } else {
                c.value.to_string()
            }
        };
        if consts.iter().all(|c| c.doc.is_empty()) {
            // Enum codes: their meaning is the field's (see Messages).
            let codes: Vec<_> = consts
                .iter()
                .map(|c| format!("`{}` = {}", c.name, value(c)))
                .collect();
            let _ = writeln!(m, "**{group}**: {}.\n", codes.join(", "));
            continue;
        }
        let _ = writeln!(
            m,
            "**{group}**\n\n| name | value | meaning |\n|---|---|---|"
        );
        for c in consts {
            let _ = writeln!(m, "| `{}` | {} | {} |", c.name, value(c), cell(&c.doc));
        }
        m += "\n";
    }
    let j = &contract.joints;
    let _ = writeln!(m, "## Joint map\n\n{}\n", j.doc);
    let _ = writeln!(
        m,
        "Leg swap at a support switch (old index → new index): {}.\n",
        j.leg_swap
            .iter()
            .map(|[a, b]| format!("{a} → {b}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    m += "| index | name | role | right foot supports: joint (parent → child) | lower, upper rad | left foot supports: joint | lower, upper rad | torque limit N·m |\n";
    m += "|---|---|---|---|---|---|---|---|\n";
    for (r, l) in j.right_support.iter().zip(&j.left_support) {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} → {} | {}, {} | {} → {} | {}, {} | {} |",
            r.index,
            r.name,
            r.role,
            r.parent_link,
            r.child_link,
            r.lower,
            r.upper,
            l.parent_link,
            l.child_link,
            l.lower,
            l.upper,
            r.torque_limit
        );
    }
    m += "\n## Messages\n\n";
    for (name, spec) in &contract.messages {
        let _ = writeln!(
            m,
            "### {name}\n\n`{}`, {} bytes, alignment {}. {}\n",
            spec.type_name,
            spec.size,
            spec.align,
            cell(&spec.doc)
        );
        m += "| offset | field | type | meaning |\n|---|---|---|---|\n";
        for f in &spec.fields {
            let ty = format!("{:?}", f.scalar).to_lowercase();
            let ty = if f.count > 1 {
                format!("{ty}[{}]", f.count)
            } else {
                ty
            };
            let _ = writeln!(
                m,
                "| {} | `{}` | {ty} | {} |",
                f.offset,
                f.name,
                cell(&f.doc)
            );
        }
        m += "\n";
    }
    m.trim_end().to_owned() + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_topic_table_names_each_service_once_with_its_notify_service() {
        let mut paths: Vec<_> = Topic::ALL.iter().map(|t| t.spec().path).collect();
        let mut shorts: Vec<_> = Topic::ALL.iter().map(|t| t.spec().short).collect();
        paths.sort();
        paths.dedup();
        shorts.sort();
        shorts.dedup();
        assert_eq!(
            (paths.len(), shorts.len()),
            (Topic::ALL.len(), Topic::ALL.len())
        );
        for t in Topic::ALL {
            let s = t.spec();
            assert_eq!(s.notify_path, format!("{}/notify", s.path), "{t:?}");
            assert!(s.qos.history <= s.qos.buffer, "{t:?}");
            assert!(
                s.qos.max_publishers >= 2,
                "{t:?}: a replacement publisher must fit"
            );
            assert_eq!(
                (
                    s.notify.max_notifiers,
                    s.notify.max_listeners,
                    s.notify.max_nodes
                ),
                (s.qos.max_publishers, s.qos.max_subscribers, s.qos.max_nodes),
                "{t:?}: every publisher notifies, every subscriber may listen"
            );
            assert!(s.notify.event_id <= s.notify.event_id_max_value);
            assert_eq!(Qos::of(t), s.qos);
        }
        assert_eq!(Topic::CameraImage.spec().payload, Payload::U8Slice);
    }

    #[test]
    fn a_contract_missing_a_topics_message_or_a_joint_is_refused() {
        let joints = |n: usize| JointMap {
            doc: "",
            leg_swap: vec![],
            right_support: (0..n)
                .map(|index| JointSpec {
                    index,
                    name: crate::joints::joint_name(index),
                    role: crate::joints::ROLES[index],
                    parent_link: String::new(),
                    child_link: String::new(),
                    lower: 0.0,
                    upper: 0.0,
                    torque_limit: 0.0,
                })
                .collect(),
            left_support: vec![],
        };
        assert_eq!(
            contract([], joints(17)).expect_err("no Truth"),
            ContractError::MissingMessage {
                topic: "truth",
                message: "Truth"
            }
        );
        let truth = MessageSpec {
            type_name: "biped::v2::Truth",
            size: 0,
            align: 8,
            doc: String::new(),
            fields: vec![],
        };
        let err = contract([truth], joints(17)).expect_err("no left table");
        assert_eq!(
            err,
            ContractError::Joints {
                side: "left",
                len: 0
            }
        );
        assert!(err.to_string().contains("left-support"), "{err}");
    }

    #[test]
    fn type_names_are_matched_to_message_names_whole() {
        assert!(names_message("biped::v2::PlantState", "PlantState"));
        assert!(!names_message("biped::v2::PlantState", "State"));
        assert!(!names_message("State", "State"));
        assert_eq!(
            crate::msg::PlantState::TYPE_NAME,
            format!("biped::v{WIRE_VERSION}::PlantState")
        );
        assert_eq!(
            crate::terms::TermsRecord::TYPE_NAME,
            format!("biped::v{WIRE_VERSION}::ControllerTerms")
        );
    }

    #[test]
    fn doc_lines_join_into_paragraphs() {
        assert_eq!(clean_doc(" a\n b\n\n c\n"), "a b\n\nc");
        assert_eq!(clean_doc(""), "");
    }

    #[test]
    fn array_types_count_their_elements() {
        assert_eq!(<[f64; 17] as WireType>::COUNT, 17);
        assert_eq!(<[f64; 17] as WireType>::SCALAR, Scalar::F64);
        assert_eq!(<u8 as WireType>::COUNT, 1);
    }
}
