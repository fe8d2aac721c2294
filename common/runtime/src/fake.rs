//! A hand-driven clock and scripted peers, for the runner's tests (and,
//! with the feature `fakes`, the fuzz targets').

use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::rc::Rc;

use flexjoint_rt::clock::{Clock, Wake};
use flexjoint_wire::channel::SendFailure;
use flexjoint_wire::port::{Inbox, Outbox};
use flexjoint_wire::wait::Waited;

/// Time moves only when the code under test waits, or a peer stalls it.
#[derive(Clone, Default)]
pub struct FakeClock {
    now: Rc<Cell<u64>>,
    stop: Rc<Cell<bool>>,
}

impl FakeClock {
    pub fn at(t: u64) -> Self {
        let c = Self::default();
        c.now.set(t);
        c
    }
    pub fn advance(&self, ns: u64) {
        self.now.set(self.now.get() + ns);
    }
    fn reach(&self, t: u64) {
        self.now.set(self.now.get().max(t));
    }
    pub fn request_stop(&self) {
        self.stop.set(true);
    }
}

impl Clock for FakeClock {
    fn now_ns(&self) -> u64 {
        self.now.get()
    }
    fn wait_until(&self, t_ns: u64, _: Wake) {
        self.reach(t_ns);
    }
    fn stop_requested(&self) -> bool {
        self.stop.get()
    }
}

/// Samples that arrive at given instants of the fake clock.
pub struct Arrivals<T> {
    clock: FakeClock,
    queue: Rc<RefCell<VecDeque<(u64, T)>>>,
    /// Waits that fail (the transport broke), by the wait's number.
    pub fail_on_wait: Option<u64>,
    waits: u64,
    /// Instants from which a new publisher (a restarted peer) sends.
    new_publisher_from: Vec<u64>,
    /// When the last sample taken had arrived.
    last_taken: Option<u64>,
    /// How long the poll that returns a sample takes (the clock moves on
    /// by it): the receive's part of a leg.
    pub receive_ns: u64,
    polled_at: Option<u64>,
}

impl<T> Arrivals<T> {
    pub fn new(clock: &FakeClock) -> Self {
        Self {
            clock: clock.clone(),
            queue: Rc::default(),
            fail_on_wait: None,
            waits: 0,
            new_publisher_from: Vec::new(),
            last_taken: None,
            receive_ns: 0,
            polled_at: None,
        }
    }
    /// The samples arriving at `at` or later come from a new publisher.
    pub fn new_publisher_from(&mut self, at: u64) {
        self.new_publisher_from.push(at);
    }
    /// A handle that schedules further arrivals.
    pub fn queue(&self) -> Rc<RefCell<VecDeque<(u64, T)>>> {
        Rc::clone(&self.queue)
    }
    pub fn push(&self, at: u64, v: T) {
        self.queue.borrow_mut().push_back((at, v));
    }
}

impl<T: Copy> Inbox<T> for Arrivals<T> {
    /// Takes the queued samples that have arrived by the deadline, in
    /// order, moving the clock to each; the first accepted one is returned.
    fn wait(&mut self, deadline_ns: u64, _: u64, mut accept: impl FnMut(&T) -> bool) -> Waited<T> {
        self.waits += 1;
        if self.fail_on_wait == Some(self.waits) {
            return Waited::Failed;
        }
        loop {
            if self.clock.stop_requested() {
                return Waited::Stopped;
            }
            let next = self.queue.borrow().front().copied();
            match next {
                Some((at, v)) if at <= deadline_ns.max(self.clock.now_ns()) => {
                    self.queue.borrow_mut().pop_front();
                    self.clock.reach(at);
                    self.last_taken = Some(at);
                    if accept(&v) {
                        self.polled_at = Some(self.clock.now_ns());
                        self.clock.advance(self.receive_ns);
                        return Waited::Got(v);
                    }
                }
                _ => {
                    self.clock.reach(deadline_ns);
                    return Waited::Timeout;
                }
            }
        }
    }

    fn publishers_seen(&self) -> u64 {
        self.last_taken.map_or(0, |t| {
            1 + self.new_publisher_from.iter().filter(|&&c| c <= t).count() as u64
        })
    }

    fn polled_at_ns(&self) -> Option<u64> {
        self.polled_at
    }
}

/// Records what is published; calls `peer` with each sample first, and
/// fails the sends whose number (from 1) is in `fail`.
pub struct Published<T> {
    pub sent: Rc<RefCell<Vec<T>>>,
    peer: Box<dyn FnMut(&T)>,
    pub fail: Vec<(u64, SendFailure)>,
    sends: u64,
    /// Sends whose sample was loaned ahead ([`Outbox::prepare`] before them).
    pub sent_prepared: Rc<std::cell::Cell<u64>>,
    prepared: bool,
    /// A send that takes time: the clock moves on by it (the publish's
    /// part of a leg).
    cost: Option<(FakeClock, u64)>,
}

impl<T> Default for Published<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T> Published<T> {
    pub fn new() -> Self {
        Self::to(|_| {})
    }
    pub fn to(peer: impl FnMut(&T) + 'static) -> Self {
        Self {
            sent: Rc::default(),
            peer: Box::new(peer),
            fail: Vec::new(),
            sends: 0,
            sent_prepared: Rc::default(),
            prepared: false,
            cost: None,
        }
    }
    /// Each send moves `clock` on by `ns`.
    pub fn taking(mut self, clock: &FakeClock, ns: u64) -> Self {
        self.cost = Some((clock.clone(), ns));
        self
    }
}

impl<T: Copy> Outbox<T> for Published<T> {
    fn send(&mut self, value: T) -> Result<(), SendFailure> {
        self.sends += 1;
        if std::mem::take(&mut self.prepared) {
            self.sent_prepared.set(self.sent_prepared.get() + 1);
        }
        if let Some((_, f)) = self.fail.iter().find(|(n, _)| *n == self.sends) {
            return Err(*f);
        }
        (self.peer)(&value);
        self.sent.borrow_mut().push(value);
        if let Some((clock, ns)) = &self.cost {
            clock.advance(*ns);
        }
        Ok(())
    }

    fn prepare(&mut self) -> bool {
        !std::mem::replace(&mut self.prepared, true)
    }
}
