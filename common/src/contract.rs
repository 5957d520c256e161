//! The wire contract as data: every message's layout (fields, types, offsets, units), every
//! topic's service name and settings, the flag bits and enum codes, and the wire version —
//! one machine-readable description from which other languages' mirrors are made.
//!
//! The messages are declared once, with [`wire_message!`](crate::wire_message), which
//! emits the `#[repr(C)]` struct *and* its [`Described`] field table from the same tokens,
//! so the description cannot drift from the code. `biped contract` prints the whole
//! [`Contract`] (assembled with the topics' settings by `ipc::service::contract`) as JSON
//! (the Python mirror `examples/python/wire.json` is that output, loaded by
//! `biped_ipc.py` at import) and as a C header ([`c_header`]); a test checks both files
//! against the code.

use serde::Serialize;

/// The version of the wire contract. It is part of every message's type name
/// (`biped::v2::PlantState`, …), which iceoryx2 compares when a process opens a service:
/// a peer built against another version fails to connect with `IncompatibleTypes`, and
/// the `ipc` crate names both types in the error. Bump it with any change of a message's
/// fields or of their meaning.
pub const WIRE_VERSION: u32 = 2;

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

/// Declares a wire message: a `#[repr(C)]`, `Copy`, `Default` struct and its [`Described`]
/// field table, from one declaration. Every field must be public, documented (meaning,
/// unit, frame) and of a [`WireType`].
///
/// With this crate's feature `iceoryx2` (which the crates that send messages over shared
/// memory enable), the struct also derives iceoryx2's `ZeroCopySend` under `type_name`, the
/// name iceoryx2 compares when a port opens a service. The feature is this crate's, not the
/// calling crate's: a crate that declares messages with it while the feature is on must
/// depend on iceoryx2 and have `iceoryx2::prelude::ZeroCopySend` in scope (the derive names
/// the trait unqualified). Without the feature, `type_name` is only the [`Described`] type
/// name.
#[macro_export]
macro_rules! wire_message {
    (
        $(#[doc = $doc:literal])*
        #[type_name($tn:literal)]
        pub struct $name:ident {
            $( $(#[doc = $fdoc:literal])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $crate::__zero_copy_send! {
            #[type_name($tn)]
            $(#[doc = $doc])*
            #[repr(C)]
            #[derive(Debug, Clone, Copy, PartialEq, Default)]
            pub struct $name {
                $( $(#[doc = $fdoc])* pub $field: $ty ),*
            }
        }

        impl $crate::contract::Described for $name {
            const TYPE_NAME: &'static str = $tn;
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
    };
}

/// The struct of [`wire_message!`](crate::wire_message) with iceoryx2's `ZeroCopySend`
/// derived under its type name (feature `iceoryx2` on).
#[cfg(feature = "iceoryx2")]
#[doc(hidden)]
#[macro_export]
macro_rules! __zero_copy_send {
    (#[type_name($tn:literal)] $($item:tt)*) => {
        #[derive(iceoryx2::prelude::ZeroCopySend)]
        #[type_name($tn)]
        $($item)*
    };
}

/// The struct of [`wire_message!`](crate::wire_message) as declared (feature `iceoryx2`
/// off).
#[cfg(not(feature = "iceoryx2"))]
#[doc(hidden)]
#[macro_export]
macro_rules! __zero_copy_send {
    (#[type_name($tn:literal)] $($item:tt)*) => {
        $($item)*
    };
}

/// A named constant of the contract (a flag bit or an enum code).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Constant {
    /// Its name.
    pub name: &'static str,
    /// Its value.
    pub value: u64,
}

/// One topic: its service, payload and settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicSpec {
    /// Service name after the domain (`plant/state`); the full name is `{domain}/{path}`.
    pub path: &'static str,
    /// The event service that wakes blocked readers: `{domain}/{path}/notify`. A publisher
    /// notifies it after every sample; a reader that sleeps on it must, so must a writer.
    pub notify_path: String,
    /// The payload's message name (a key of [`Contract::messages`]); for a slice topic, the
    /// user header's.
    pub message: &'static str,
    /// Payload: `"fixed"` (one message) or `"u8_slice"` (the message is the user header, the
    /// payload a byte slice).
    pub payload: &'static str,
    /// Who publishes it.
    pub publisher: &'static str,
    /// History for late joiners, samples.
    pub history: usize,
    /// Subscriber buffer, samples.
    pub buffer: usize,
    /// Publishers per service.
    pub max_publishers: usize,
    /// Subscribers per service.
    pub max_subscribers: usize,
    /// Nodes per service.
    pub max_nodes: usize,
    /// Samples a subscriber may hold at once (zero-copy views), for a slice topic.
    pub max_borrowed_samples: usize,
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
    /// Topics, by short name.
    pub topics: std::collections::BTreeMap<&'static str, TopicSpec>,
    /// Flag bits and enum codes, by group (`state_flags`, `torque_flags`, …).
    pub constants: std::collections::BTreeMap<&'static str, Vec<Constant>>,
}

/// The C header of `contract`: one `struct` per message with `_Static_assert`s on size and
/// every offset, the constants as `#define`s.
pub fn c_header(contract: &Contract) -> String {
    let mut h = String::new();
    h += "/* The biped wire contract, generated by `biped contract --c-header`; do not edit. */\n";
    h += "#ifndef BIPED_WIRE_H\n#define BIPED_WIRE_H\n#include <stddef.h>\n#include <stdint.h>\n\n";
    h += &format!("#define BIPED_WIRE_VERSION {}\n\n", contract.version);
    for (group, consts) in &contract.constants {
        for c in consts {
            h += &format!(
                "#define BIPED_{}_{} {}u\n",
                group.to_uppercase(),
                c.name.to_uppercase(),
                c.value
            );
        }
        h += "\n";
    }
    for (name, m) in &contract.messages {
        h += &format!(
            "/* {}\n * iceoryx2 type name \"{}\", {} bytes. */\n",
            m.doc.replace("*/", "* /"),
            m.type_name,
            m.size
        );
        h += &format!("typedef struct biped_{name} {{\n");
        for f in &m.fields {
            let dims = if f.count > 1 {
                format!("[{}]", f.count)
            } else {
                String::new()
            };
            h += &format!(
                "    {} {}{dims}; /* {} */\n",
                f.scalar.c_type(),
                f.name,
                f.doc.replace("*/", "* /")
            );
        }
        h += &format!("}} biped_{name};\n");
        h += &format!(
            "_Static_assert(sizeof(biped_{name}) == {}, \"biped_{name} size\");\n",
            m.size
        );
        for f in &m.fields {
            h += &format!(
                "_Static_assert(offsetof(biped_{name}, {}) == {}, \"biped_{name}.{}\");\n",
                f.name, f.offset, f.name
            );
        }
        h += "\n";
    }
    h += "#endif\n";
    h
}

#[cfg(test)]
mod tests {
    use super::*;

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
