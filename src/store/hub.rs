//! Fan-out of events to any number of subscribers: an append-only log that each
//! subscriber reads at its own pace. Publishing takes a lock for a push and never
//! waits on a subscriber, so a slow or gone one cannot slow the producer; a late
//! subscriber can start from the beginning and see the history so far.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};

struct Log<T> {
    items: Vec<T>,
    closed: bool,
}

/// The publishing side; clones share one log.
pub struct Hub<T> {
    shared: Arc<(Mutex<Log<T>>, Condvar)>,
}

impl<T> Clone for Hub<T> {
    fn clone(&self) -> Self {
        Hub {
            shared: Arc::clone(&self.shared),
        }
    }
}

impl<T: Clone> Default for Hub<T> {
    fn default() -> Self {
        Hub::new()
    }
}

impl<T: Clone> Hub<T> {
    pub fn new() -> Hub<T> {
        Hub {
            shared: Arc::new((
                Mutex::new(Log {
                    items: Vec::new(),
                    closed: false,
                }),
                Condvar::new(),
            )),
        }
    }

    fn log(&self) -> MutexGuard<'_, Log<T>> {
        // A subscriber that panicked mid-read leaves the log intact: keep going.
        self.shared.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn publish(&self, item: T) {
        self.log().items.push(item);
        self.shared.1.notify_all();
    }

    /// No more items will come; subscribers drain what is there, then see the end.
    pub fn close(&self) {
        self.log().closed = true;
        self.shared.1.notify_all();
    }

    /// A subscriber that sees every item, the earlier ones first.
    pub fn subscribe_from_start(&self) -> Subscriber<T> {
        Subscriber {
            hub: self.clone(),
            next: 0,
        }
    }

    /// A subscriber that sees the items published from now on.
    pub fn subscribe(&self) -> Subscriber<T> {
        let next = self.log().items.len();
        Subscriber {
            hub: self.clone(),
            next,
        }
    }

    /// Everything published so far.
    pub fn history(&self) -> Vec<T> {
        self.log().items.clone()
    }
}

/// One reader of a hub, with its own position in the log.
pub struct Subscriber<T> {
    hub: Hub<T>,
    next: usize,
}

impl<T: Clone> Subscriber<T> {
    /// The next item, waiting for it; `None` once the hub is closed and drained.
    pub fn recv(&mut self) -> Option<T> {
        let (_, changed) = &*self.hub.shared;
        let mut log = self.hub.log();
        loop {
            if let Some(item) = log.items.get(self.next) {
                self.next += 1;
                return Some(item.clone());
            }
            if log.closed {
                return None;
            }
            log = changed.wait(log).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// Every item published since the last call, without waiting.
    pub fn drain(&mut self) -> Vec<T> {
        let log = self.hub.log();
        let new = log.items[self.next.min(log.items.len())..].to_vec();
        self.next = log.items.len();
        new
    }

    /// The hub is closed and this subscriber has seen everything.
    pub fn is_finished(&self) -> bool {
        let log = self.hub.log();
        log.closed && self.next >= log.items.len()
    }
}

impl<T: Clone> Iterator for Subscriber<T> {
    type Item = T;

    fn next(&mut self) -> Option<T> {
        self.recv()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_subscriber_sees_every_item_in_order_at_its_own_pace() {
        let hub = Hub::new();
        let mut early = hub.subscribe();
        hub.publish(1);
        hub.publish(2);
        let mut late = hub.subscribe();
        let mut replay = hub.subscribe_from_start();
        hub.publish(3);
        assert_eq!(early.drain(), [1, 2, 3]);
        assert_eq!(late.drain(), [3]);
        assert_eq!(replay.recv(), Some(1));
        hub.close();
        assert_eq!(replay.collect::<Vec<_>>(), [2, 3]);
        assert!(early.is_finished());
        assert_eq!(early.recv(), None);
        assert_eq!(hub.history(), [1, 2, 3]);
    }

    #[test]
    fn a_subscriber_that_never_reads_does_not_hold_up_the_publisher() {
        let hub = Hub::new();
        let _idle = hub.subscribe();
        let publisher = {
            let hub = hub.clone();
            std::thread::spawn(move || {
                for i in 0..10_000 {
                    hub.publish(i);
                }
                hub.close();
            })
        };
        publisher.join().unwrap();
        let mut reader = hub.subscribe_from_start();
        assert_eq!(reader.by_ref().count(), 10_000);
    }

    #[test]
    fn a_waiting_subscriber_wakes_on_publish_and_on_close() {
        let hub: Hub<u32> = Hub::new();
        let mut sub = hub.subscribe();
        let reader = std::thread::spawn(move || (sub.recv(), sub.recv()));
        hub.publish(7);
        hub.close();
        assert_eq!(reader.join().unwrap(), (Some(7), None));
    }
}
