//! The Zenoh side of a bridge: one peer-to-peer session over the endpoint given, nothing
//! discovered (no multicast scouting, no gossip), so a bridge talks only to the peer named on
//! its command line.

use std::time::Duration;

use anyhow::{Context, Result};
use ipc::service::Topic;

/// Where this bridge meets its peer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Accept the peer's connection here (`tcp/127.0.0.1:7447`).
    Listen(String),
    /// Connect to the peer here, retrying until it answers (`tcp/HOST:7447`).
    Connect(String),
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Listen(e) => write!(f, "listening on {e}"),
            Endpoint::Connect(e) => write!(f, "connecting to {e}"),
        }
    }
}

/// How long a connecting bridge waits before it tries again after a failed or dropped
/// connection, at first; the wait doubles up to [`RETRY_MAX`].
pub const RETRY_FIRST: Duration = Duration::from_millis(100);
/// The longest wait between two connection attempts.
pub const RETRY_MAX: Duration = Duration::from_millis(500);

/// The Zenoh configuration of a bridge at `endpoint`: peer mode, only that endpoint, no
/// discovery; a connecting bridge's `open` returns at once and the connection is retried in
/// the background, so a bridge started before its peer (or one whose peer died) keeps trying.
pub fn config(endpoint: &Endpoint) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let quoted = |e: &str| serde_json::Value::from(e).to_string();
    let mut set = |key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| anyhow::anyhow!("zenoh config {key} = {value}: {e}"))
    };
    set("mode", "\"peer\"".into())?;
    set("scouting/multicast/enabled", "false".into())?;
    set("scouting/gossip/enabled", "false".into())?;
    match endpoint {
        Endpoint::Listen(e) => {
            set("listen/endpoints", format!("[{}]", quoted(e)))?;
            set("connect/endpoints", "[]".into())?;
        }
        Endpoint::Connect(e) => {
            set("listen/endpoints", "[]".into())?;
            set("connect/endpoints", format!("[{}]", quoted(e)))?;
            // Zenoh's peer defaults, said here because the behaviour depends on them: no
            // limit on the connection attempts (-1) and no exit when they fail, so that the
            // connector runs in the background and `open` returns at once.
            set("connect/timeout_ms", "-1".into())?;
            set("connect/exit_on_failure", "false".into())?;
            set(
                "connect/retry",
                format!(
                    "{{ period_init_ms: {}, period_max_ms: {}, period_increase_factor: 2 }}",
                    RETRY_FIRST.as_millis(),
                    RETRY_MAX.as_millis()
                ),
            )?;
        }
    }
    Ok(c)
}

/// Opens the session at `endpoint`.
pub fn open(endpoint: &Endpoint) -> Result<zenoh::Session> {
    use zenoh::Wait;
    zenoh::open(config(endpoint)?)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("cannot open the Zenoh session {endpoint}"))
}

/// The Zenoh key of `topic` under `prefix`: `{prefix}/v{wire version}/{topic path}`, e.g.
/// `biped/v2/plant/state`. The iceoryx2 domains of the two sides may differ; the key does not
/// carry them. The wire version in the key keeps bridges of different contracts apart.
pub fn key(prefix: &str, topic: Topic) -> String {
    format!(
        "{prefix}/v{}/{}",
        common::contract::WIRE_VERSION,
        topic.spec().path
    )
}

/// The topic whose key (under `prefix`) is `key`, if any.
pub fn topic_of(prefix: &str, key: &str) -> Option<Topic> {
    Topic::ALL
        .into_iter()
        .find(|&t| self::key(prefix, t) == key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_and_carry_the_wire_version() {
        for t in Topic::ALL {
            let k = key("biped", t);
            assert!(k.starts_with("biped/v2/"), "{k}");
            assert_eq!(topic_of("biped", &k), Some(t));
            assert_eq!(topic_of("other", &k), None);
        }
    }

    #[test]
    fn configs_name_only_the_given_endpoint() {
        for e in [
            Endpoint::Listen("tcp/127.0.0.1:7447".into()),
            Endpoint::Connect("tcp/127.0.0.1:7447".into()),
        ] {
            let c = config(&e).expect("config");
            let text = format!("{c}");
            assert!(text.contains("tcp/127.0.0.1:7447"), "{text}");
        }
    }
}
