//! The relay's one use of the run's event services (docs/ipc.md, "Event ids"): wait
//! for "a sample was sent" on a service, and tell a service's readers that one was.
//! Everything else of the relay handles samples only, so a change of the wake-up
//! mechanism touches this module alone.
//!
//! The world and the agents sleep on the run's wake-up words ([`msgs::wake`],
//! docs/ipc.md "Waking the world and the agents"), not on these events: a relay that
//! stands in for remote agents bumps the commands' arrival count after each command it
//! publishes, and one that stands in for the world bumps the step word after each
//! estimates sample it republishes — exactly what local processes do. It still
//! notifies the iceoryx2 event too, for outside listeners.

use msgs::ipc::{self, Ipc, RunId, EV_DATA, EV_HELLO};
use msgs::wake::Wake;
use std::time::Duration;

/// Waits on one event service of a run.
pub struct Waiter {
    listener: ipc::IpcListener,
    /// Listeners that only have to exist (the world's start-up gate counts a
    /// listener named `agent-k` for every satellite a relay carries).
    _more: Vec<ipc::IpcListener>,
    _svc: ipc::EventService,
}

/// What a wait ended with.
#[derive(Debug, PartialEq, Eq)]
pub enum Woke {
    /// An event came (or the wait timed out: the caller drains its samples either way).
    Ready,
    /// A signal asked the process to end.
    Signal,
}

impl Waiter {
    /// A listener named `port` on the event service `R/<what>`.
    pub fn new(
        node: &iceoryx2::node::Node<Ipc>,
        run: &RunId,
        what: &str,
        n: usize,
        port: &str,
    ) -> Result<Self, String> {
        Self::many(node, run, what, n, &[port.to_string()])
    }

    /// Listeners named `ports` (at least one) on `R/<what>`; waits on the first.
    pub fn many(
        node: &iceoryx2::node::Node<Ipc>,
        run: &RunId,
        what: &str,
        n: usize,
        ports: &[String],
    ) -> Result<Self, String> {
        let svc = ipc::event_service(node, run, what, n)?;
        let (listener, more) = first_and_rest(ports, |p| ipc::listener(&svc, p), "waiter")?;
        Ok(Self {
            listener,
            _more: more,
            _svc: svc,
        })
    }

    /// Blocks until an event arrives or `t` has passed.
    pub fn wait(&self, t: Duration) -> Result<Woke, String> {
        match self.listener.timed_wait(|_| {}, t) {
            Ok(_) => Ok(Woke::Ready),
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(Woke::Signal),
            Err(e) => Err(format!("waiting for events: {e:?}")),
        }
    }
}

/// The ports named `ports` (at least one), made by `make`: the first, which is used,
/// and the others, which only have to exist.
fn first_and_rest<T>(
    ports: &[String],
    make: impl Fn(&str) -> Result<T, String>,
    who: &str,
) -> Result<(T, Vec<T>), String> {
    let mut v = ports
        .iter()
        .map(|p| make(p))
        .collect::<Result<Vec<_>, _>>()?;
    if v.is_empty() {
        return Err(format!("a {who} needs a port"));
    }
    let first = v.remove(0);
    Ok((first, v))
}

/// Notifies one event service of a run.
pub struct Teller {
    notifier: ipc::IpcNotifier,
    _more: Vec<ipc::IpcNotifier>,
    _svc: ipc::EventService,
    /// The run's wake-up words and which one a sample of this service moves.
    wake: Wake,
    commands: bool,
}

impl Teller {
    /// A notifier named `port` on the event service `R/<what>`.
    pub fn new(
        node: &iceoryx2::node::Node<Ipc>,
        run: &RunId,
        what: &str,
        n: usize,
        port: &str,
    ) -> Result<Self, String> {
        Self::many(node, run, what, n, &[port.to_string()])
    }

    /// Notifiers named `ports` (at least one) on `R/<what>`; notifies through the first.
    pub fn many(
        node: &iceoryx2::node::Node<Ipc>,
        run: &RunId,
        what: &str,
        n: usize,
        ports: &[String],
    ) -> Result<Self, String> {
        let svc = ipc::event_service(node, run, what, n)?;
        let (notifier, more) = first_and_rest(ports, |p| ipc::notifier(&svc, p), "teller")?;
        Ok(Self {
            notifier,
            _more: more,
            _svc: svc,
            wake: Wake::open(run)?,
            commands: what == "commands",
        })
    }

    /// "A sample was just sent": a command counts as an arrival for the world; an
    /// estimates sample moves the agents' step word.
    pub fn data(&self) -> Result<(), String> {
        if self.commands {
            self.wake.command_sent();
        } else {
            self.wake.publish_step();
        }
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| format!("notify: {e:?}"))
    }

    /// "An agent has created all its ports" (the world's start-up gate).
    pub fn hello(&self) -> Result<(), String> {
        use iceoryx2::prelude::EventId;
        self.notifier
            .notify_with_custom_event_id(EventId::new(EV_HELLO))
            .map(|_| ())
            .map_err(|e| format!("notify: {e:?}"))
    }
}

/// The event id of "a sample was sent", for tests of this module's users.
pub const DATA: usize = EV_DATA;

/// The run's two event services whose ports the start-up gate lists (estimates,
/// commands).
pub fn services(
    node: &iceoryx2::node::Node<Ipc>,
    run: &RunId,
    n: usize,
) -> Result<(ipc::EventService, ipc::EventService), String> {
    Ok((
        ipc::event_service(node, run, "estimates", n)?,
        ipc::event_service(node, run, "commands", n)?,
    ))
}
