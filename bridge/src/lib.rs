//! The bridge process: joins one iceoryx2 domain to a Zenoh session, so that the plant can run
//! on one host and vision and the controller on another (`docs/bridge.md`).
//!
//! `bridge run --domain A --listen tcp/127.0.0.1:7447` on the plant's host and
//! `bridge run --domain B --connect tcp/HOST:7447` on the other: each forwards what its
//! domain's processes publish to the other side and publishes there what comes back
//! ([`forward`]), over one peer-to-peer Zenoh link ([`link`]).

pub mod forward;
pub mod link;
pub mod run;
