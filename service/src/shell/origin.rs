//! The publisher an input stream is taken from (one producer per stream).
//!
//! The service locks onto the publisher of the first sample of `ssgc/esg` (and, apart, of
//! `ssgc/aiding`). A sample of another publisher is
//! - a **restart** when the locked publisher is no longer registered on the service (it
//!   stopped, or was killed and its node cleaned up): the lock moves to the new publisher,
//!   whose time base the caller takes at this sample;
//! - **foreign** while the locked publisher is still registered: rejected and counted
//!   (`RejectReason::ForeignPublisher`), never used. With `max_publishers = 1` iceoryx2 refuses
//!   a second producer at start; this check covers what reaches the service anyway (a service
//!   created with more publishers by an older build, a test injector).
//!
//! The registry is read only when a sample's origin differs from the lock, so the working
//! rate pays one comparison. Naming the source ([`OriginLock::source`], for the status)
//! allocates once per new publisher.
//!
//! ```
//! use ssgc_service::shell::origin::{Origin, OriginLock};
//!
//! let mut lock = OriginLock::default();
//! assert_eq!(lock.check(7u8, |_| true), Origin::First);
//! assert_eq!(lock.check(7, |_| true), Origin::Locked);
//! assert_eq!(lock.check(8, |_| true), Origin::Foreign); // 7 still registered
//! assert_eq!(lock.check(8, |_| false), Origin::Replaced); // 7 gone: a restart
//! assert_eq!(lock.check(7, |_| true), Origin::Foreign);
//! ```

use bus_schema::ports::{self, PubSubService};
use bus_schema::{StreamSource, Topic};
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::prelude::ipc;

/// Where a sample comes from, relative to the locked publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// The locked publisher.
    Locked,
    /// The stream's first sample: now locked.
    First,
    /// A new publisher after the locked one left: now locked (a restarted producer).
    Replaced,
    /// Another publisher while the locked one is registered: reject, do not use.
    Foreign,
}

impl Origin {
    /// True for a sample to use.
    pub fn is_accepted(self) -> bool {
        self != Origin::Foreign
    }

    /// True when the lock moved to a new publisher (its sequence starts afresh).
    pub fn is_new_publisher(self) -> bool {
        self == Origin::Replaced
    }
}

/// The publisher one stream is locked onto; `Id` is the publisher id (generic for tests).
#[derive(Debug, Clone)]
pub struct OriginLock<Id = UniquePublisherId> {
    locked: Option<Id>,
    source: StreamSource,
}

impl<Id> Default for OriginLock<Id> {
    fn default() -> Self {
        Self {
            locked: None,
            source: StreamSource::default(),
        }
    }
}

impl<Id: Copy + PartialEq> OriginLock<Id> {
    /// Classifies a sample of publisher `origin`; `registered(id)` tells whether publisher
    /// `id` is still registered on the service (asked only when `origin` is not the lock).
    pub fn check(&mut self, origin: Id, registered: impl FnOnce(&Id) -> bool) -> Origin {
        match self.locked {
            Some(locked) if locked == origin => Origin::Locked,
            None => {
                self.lock(origin);
                Origin::First
            }
            Some(locked) if registered(&locked) => Origin::Foreign,
            Some(_) => {
                self.lock(origin);
                Origin::Replaced
            }
        }
    }

    fn lock(&mut self, origin: Id) {
        self.locked = Some(origin);
        self.source = StreamSource::default();
    }

    /// The locked publisher's process, once [`OriginLock::set_source`] named it.
    pub fn source(&self) -> StreamSource {
        self.source
    }

    /// Records the locked publisher's process.
    pub fn set_source(&mut self, source: StreamSource) {
        self.source = source;
    }
}

impl OriginLock {
    /// [`OriginLock::check`] against the publishers registered on `service`; on a new lock,
    /// names its process (node name and pid) and logs it.
    pub fn check_on<T: Topic>(
        &mut self,
        service: &PubSubService<ipc::Service, T>,
        origin: UniquePublisherId,
    ) -> Origin {
        let verdict = self.check(origin, |locked| {
            ports::publisher_node(service, locked).is_some()
        });
        if matches!(verdict, Origin::First | Origin::Replaced) {
            let source = match ports::publisher_node(service, &origin) {
                Some(node) => {
                    let who = ports::identify_node::<ipc::Service>(&node);
                    tracing::info!("{}: taking the samples of {who}", T::QOS.service);
                    StreamSource::new(&who.name, who.pid.unwrap_or(0))
                }
                None => StreamSource::default(), // it left already
            };
            self.set_source(source);
        }
        verdict
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_registry_is_asked_only_for_another_publisher() {
        let mut lock = OriginLock::default();
        assert_eq!(lock.check(1u32, |_| panic!("not asked")), Origin::First);
        assert_eq!(lock.check(1, |_| panic!("not asked")), Origin::Locked);
        let mut asked = None;
        assert_eq!(
            lock.check(2, |id| {
                asked = Some(*id);
                true
            }),
            Origin::Foreign
        );
        assert_eq!(asked, Some(1), "asked about the locked publisher");
        assert!(!Origin::Foreign.is_accepted() && Origin::Replaced.is_new_publisher());
        assert!(!Origin::First.is_new_publisher() && Origin::Locked.is_accepted());
    }

    #[test]
    fn a_new_lock_forgets_the_old_source() {
        let mut lock = OriginLock::default();
        lock.check(1u32, |_| true);
        lock.set_source(StreamSource::new("ssgc-sim", 10));
        assert_eq!(lock.check(2, |_| true), Origin::Foreign);
        assert_eq!(lock.source().pid, 10, "a foreign sample changes nothing");
        assert_eq!(lock.check(2, |_| false), Origin::Replaced);
        assert!(!lock.source().is_known());
    }
}
