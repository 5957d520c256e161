//! Every iceoryx2 service name of the system, built in one place from a run prefix
//! (the `--domain` flag) and the topic table ([`Topic`], declared with the wire in
//! [`common::contract`]), so that parallel runs and tests never collide.
//!
//! A [`Domain`] isolates a run by names, within iceoryx2's one default prefix (so that
//! iceoryx2's own `iox2` command line sees every run with no config of its own):
//!
//! - every service name starts with it (`{domain}/plant/state`, …), which is what
//!   `iox2 service list` shows;
//! - every node name too: `{domain}.{role}-{pid}` ([`Domain::node_name`]), which is what
//!   `iox2 node list` shows and how the files of a domain's nodes are found.
//!
//! The domain is restricted to `[A-Za-z0-9-]`, 1 to [`Domain::MAX_LEN`] characters: no `/`
//! (it would nest service names) and no `.` (it ends the domain in node names), so no
//! domain's names can be taken for another's (`a/…` is not a prefix of `a-b/…`).

use std::fmt;

pub use common::contract::Topic;

/// Default run prefix when no `--domain` is given.
pub const DEFAULT_DOMAIN: &str = "biped";

/// Why a string is not a valid [`Domain`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DomainError {
    /// The domain is the empty string.
    #[error("the domain (run prefix) must not be empty")]
    Empty,
    /// The domain is longer than [`Domain::MAX_LEN`].
    #[error("the domain {domain:?} has {len} characters, at most {max} are allowed")]
    TooLong {
        /// The rejected domain.
        domain: String,
        /// Its length in bytes.
        len: usize,
        /// [`Domain::MAX_LEN`].
        max: usize,
    },
    /// The domain contains a character outside `[A-Za-z0-9-]`.
    #[error(
        "the domain {domain:?} contains {character:?} at byte {position}; \
         only ASCII letters, digits and '-' are allowed"
    )]
    InvalidCharacter {
        /// The rejected domain.
        domain: String,
        /// The first offending character.
        character: char,
        /// Its byte offset.
        position: usize,
    },
}

/// A validated run prefix. See the module documentation for the rules and why.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Domain(String);

impl Domain {
    /// Longest allowed domain, in bytes. iceoryx2 file names are limited to 255 bytes and
    /// service names to 255 characters; 32 leaves ample room for hashes and suffixes.
    pub const MAX_LEN: usize = 32;

    /// Validates `name` as a domain.
    pub fn new(name: &str) -> Result<Self, DomainError> {
        if name.is_empty() {
            return Err(DomainError::Empty);
        }
        if name.len() > Self::MAX_LEN {
            return Err(DomainError::TooLong {
                domain: name.to_owned(),
                len: name.len(),
                max: Self::MAX_LEN,
            });
        }
        if let Some((position, character)) = name
            .char_indices()
            .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '-'))
        {
            return Err(DomainError::InvalidCharacter {
                domain: name.to_owned(),
                character,
                position,
            });
        }
        Ok(Self(name.to_owned()))
    }

    /// A fresh domain for a test or benchmark: `{tag}-{pid}-{counter}-{nanos}`, truncated
    /// to [`Domain::MAX_LEN`]. `tag` is sanitised to the allowed characters.
    pub fn unique(tag: &str) -> Self {
        use std::sync::atomic::{AtomicU32, Ordering};
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let clean: String = tag
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
            .take(8)
            .collect();
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let mut name = format!(
            "{}-{}-{}-{:x}",
            if clean.is_empty() { "t" } else { &clean },
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed),
            nanos
        );
        name.truncate(Self::MAX_LEN);
        Self(name)
    }

    /// The domain as given.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 node name of `role` in this domain for this process:
    /// `{domain}.{role}-{pid}`.
    pub fn node_name(&self, role: &str) -> String {
        format!("{}.{role}-{}", self.0, std::process::id())
    }

    /// Whether the iceoryx2 node named `name` belongs to this domain.
    pub fn owns_node(&self, name: &str) -> bool {
        name.strip_prefix(self.0.as_str())
            .is_some_and(|rest| rest.starts_with('.'))
    }

    /// The full service name of `topic` in this domain, e.g. `biped/plant/state`.
    pub fn service_name(&self, topic: Topic) -> String {
        format!("{}/{}", self.0, topic.spec().path)
    }

    /// The event service that wakes blocked readers of `topic`: the topic's name plus
    /// `/notify`, e.g. `biped/plant/state/notify`.
    pub fn event_service_name(&self, topic: Topic) -> String {
        format!("{}/{}", self.0, topic.spec().notify_path)
    }
}

impl Default for Domain {
    fn default() -> Self {
        Self(DEFAULT_DOMAIN.to_owned())
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for Domain {
    type Err = DomainError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_carry_the_domain() {
        let d = Domain::new("run-7").expect("valid");
        assert_eq!(d.service_name(Topic::PlantState), "run-7/plant/state");
        assert_eq!(d.service_name(Topic::Torque), "run-7/controller/torque");
        assert_eq!(d.service_name(Topic::HeadPose), "run-7/vision/psi");
        assert_eq!(d.service_name(Topic::CameraImage), "run-7/camera/image");
        assert_eq!(d.service_name(Topic::EvalTruth), "run-7/eval/truth");
        assert_eq!(
            d.event_service_name(Topic::Torque),
            "run-7/controller/torque/notify"
        );
        assert!(d.node_name("plant").starts_with("run-7.plant-"));
        assert!(d.owns_node(&d.node_name("vision")));
        assert!(!Domain::new("run")
            .expect("valid")
            .owns_node(&d.node_name("vision")));
        assert_eq!(Domain::default().as_str(), DEFAULT_DOMAIN);
    }

    #[test]
    fn invalid_domains_are_rejected_clearly() {
        assert_eq!(Domain::new(""), Err(DomainError::Empty));
        assert!(matches!(
            Domain::new(&"x".repeat(33)),
            Err(DomainError::TooLong { len: 33, .. })
        ));
        let err = Domain::new("a/b").expect_err("slash");
        assert_eq!(
            err,
            DomainError::InvalidCharacter {
                domain: "a/b".into(),
                character: '/',
                position: 1
            }
        );
        assert!(err.to_string().contains("'/'"));
        assert!(
            Domain::new("a_b").is_err(),
            "underscore breaks prefix-freeness"
        );
        assert!(Domain::new("a b").is_err());
        assert!(Domain::new("ü").is_err());
    }

    #[test]
    fn unique_domains_are_valid_and_distinct() {
        let a = Domain::unique("ipc test!");
        let b = Domain::unique("ipc test!");
        assert_ne!(a, b);
        for d in [&a, &b] {
            assert_eq!(Domain::new(d.as_str()).as_ref(), Ok(d));
        }
        let long = Domain::unique(&"y".repeat(100));
        assert!(long.as_str().len() <= Domain::MAX_LEN);
    }
}
