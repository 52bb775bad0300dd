//! iceoryx2 ports for the topics of [`crate::topics`], paired with their
//! event services, and the node every stage process opens.
//!
//! - [`open_node`]: the process's node, after removing the stale resources
//!   of dead nodes (a stage killed with `kill -9` leaves its ports behind).
//! - [`Outlet`] / [`Inlet`]: one fixed-size struct per sample, the publisher
//!   with a notifier, the subscriber with a listener (attach
//!   [`Subscribed::listener`] to a `WaitSet`); both subscribers are one
//!   [`Subscribed`] type.
//! - [`FrameOutlet`] / [`FrameInlet`]: frames as `[u8]` samples with a
//!   [`FrameHeader`]; the writer fills the loaned shared memory directly and
//!   the reader borrows it: no copy on either side.
//!
//! Every port is created with exactly the bounds of its [`TopicSpec`], so
//! every process agrees on the service's static configuration.

use std::fmt;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::builder::publish_subscribe::Builder as PubSubBuilder;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::topics::{FrameHeader, TopicSpec};

/// The iceoryx2 service flavour of every pipetrack port: inter-process.
pub type Ipc = ipc::Service;

/// A frame sample as received: header + borrowed pixels in shared memory.
pub type FrameSample = Sample<Ipc, [u8], FrameHeader>;

/// An iceoryx2 call failed: what was being done, and iceoryx2's error.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IpcError {
    /// What was being done (`"open service pipetrack/frames"`).
    pub context: String,
    /// iceoryx2's error, as debug text.
    pub detail: String,
}

impl IpcError {
    fn new(context: impl Into<String>, detail: impl fmt::Debug) -> Self {
        IpcError {
            context: context.into(),
            detail: format!("{detail:?}"),
        }
    }
}

impl fmt::Display for IpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot {}: {}", self.context, self.detail)
    }
}

impl std::error::Error for IpcError {}

/// Nanoseconds of `CLOCK_MONOTONIC`: the clock of every timestamp in the
/// topics (V4L2 timestamps buffers with it too), shared by all processes of
/// the machine.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    debug_assert_eq!(rc, 0);
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// How many dead nodes [`open_node`] cleaned up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes whose resources were removed.
    pub removed: u64,
    /// Dead nodes that could not be removed (no permission, or another
    /// process is removing them).
    pub failed: u64,
}

/// Creates the node `name` (e.g. `pipetrack/vision`), then removes the stale
/// resources of every dead node of the machine (their ports stop counting
/// against the services' limits and their samples are returned).
///
/// `config`: an iceoryx2 configuration to use instead of the global one
/// (`None`: iceoryx2's search — `./config/iceoryx2.toml`, the user's, then
/// `/etc/iceoryx2/iceoryx2.toml`, else built-in defaults). The node handles
/// SIGINT and SIGTERM: `WaitSet` waits and [`Node::wait`] return a
/// termination request instead of the process dying.
///
/// Errors: an invalid name, or iceoryx2 cannot create the node.
pub fn open_node(name: &str, config: Option<&Config>) -> Result<(Node<Ipc>, Cleanup), IpcError> {
    let node_name = NodeName::new(name).map_err(|e| IpcError::new(format!("use node name {name:?}"), e))?;
    let mut builder = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests);
    if let Some(c) = config {
        builder = builder.config(c);
    }
    let node = builder
        .create::<Ipc>()
        .map_err(|e| IpcError::new(format!("create node {name}"), e))?;
    let state = node.blocking_cleanup_dead_nodes(Duration::from_millis(500));
    Ok((
        node,
        Cleanup {
            removed: state.cleanups,
            failed: state.failed_cleanups,
        },
    ))
}

/// Loads an iceoryx2 configuration file.
///
/// Errors: the file is missing, unreadable or not a valid iceoryx2 config.
pub fn load_iceoryx2_config(path: &std::path::Path) -> Result<Config, IpcError> {
    let text = path.to_string_lossy();
    let file = FilePath::new(text.as_bytes()).map_err(|e| IpcError::new(format!("use path {text}"), e))?;
    Config::from_file(&file).map_err(|e| IpcError::new(format!("load iceoryx2 config {text}"), e))
}

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| IpcError::new(format!("use service name {name:?}"), e))
}

/// Opens (or creates) the event service `name` with the bounds of `spec`
/// (notifiers = publishers, listeners = subscribers).
pub fn open_event(node: &Node<Ipc>, name: &str, spec: &TopicSpec) -> Result<EventFactory<Ipc>, IpcError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(spec.max_publishers)
        .max_listeners(spec.max_subscribers)
        .max_nodes(spec.max_nodes)
        .open_or_create()
        .map_err(|e| IpcError::new(format!("open event service {name}"), e))
}

/// Opens (or creates) the publish-subscribe service `name` for `T` with the
/// bounds of `spec` (safe overflow on).
pub fn open_fixed<T: ZeroCopySend + Copy + fmt::Debug + 'static>(
    node: &Node<Ipc>,
    name: &str,
    spec: &TopicSpec,
) -> Result<PubSubFactory<Ipc, T, ()>, IpcError> {
    with_bounds(
        node.service_builder(&service_name(name)?).publish_subscribe::<T>(),
        spec,
    )
    .open_or_create()
    .map_err(|e| IpcError::new(format!("open service {name}"), e))
}

/// Opens (or creates) the frame service `name` with the bounds of `spec`
/// ([`FRAMES`](crate::topics::FRAMES) or [`SIM_CAMERA`](crate::topics::SIM_CAMERA)).
pub fn open_frames(
    node: &Node<Ipc>,
    name: &str,
    spec: &TopicSpec,
) -> Result<PubSubFactory<Ipc, [u8], FrameHeader>, IpcError> {
    let builder = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>();
    with_bounds(builder, spec)
        .open_or_create()
        .map_err(|e| IpcError::new(format!("open service {name}"), e))
}

/// A publish-subscribe service builder with the bounds of `spec` and safe
/// overflow on: what every process must agree on for the service to open.
fn with_bounds<P, H>(builder: PubSubBuilder<P, H, Ipc>, spec: &TopicSpec) -> PubSubBuilder<P, H, Ipc>
where
    P: fmt::Debug + IceoryxSend + ?Sized,
    H: fmt::Debug + ZeroCopySend,
{
    builder
        .max_publishers(spec.max_publishers)
        .max_subscribers(spec.max_subscribers)
        .max_nodes(spec.max_nodes)
        .subscriber_max_buffer_size(spec.queue)
        .subscriber_max_borrowed_samples(spec.borrowed)
        .history_size(spec.history)
        .enable_safe_overflow(true)
}

/// The notifier on the event service beside topic `name`.
fn notifier_beside(node: &Node<Ipc>, name: &str, spec: &TopicSpec) -> Result<Notifier<Ipc>, IpcError> {
    open_event(node, name, spec)?
        .notifier_builder()
        .create()
        .map_err(|e| IpcError::new(format!("create notifier on {name}"), e))
}

/// The listener on the event service beside topic `name`.
fn listener_beside(node: &Node<Ipc>, name: &str, spec: &TopicSpec) -> Result<Listener<Ipc>, IpcError> {
    open_event(node, name, spec)?
        .listener_builder()
        .create()
        .map_err(|e| IpcError::new(format!("create listener on {name}"), e))
}

/// Publisher of one fixed-size struct per sample, with its notifier.
pub struct Outlet<T: ZeroCopySend + Copy + fmt::Debug + 'static> {
    name: String,
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
}

impl<T: ZeroCopySend + Copy + fmt::Debug + 'static> Outlet<T> {
    /// A publisher on service `name` with the bounds of `spec`, and a
    /// notifier on the event service beside it.
    pub fn create(node: &Node<Ipc>, name: &str, spec: &TopicSpec) -> Result<Self, IpcError> {
        let service = open_fixed::<T>(node, name, spec)?;
        let publisher = service
            .publisher_builder()
            .max_loaned_samples(spec.publisher_loans)
            .create()
            .map_err(|e| IpcError::new(format!("create publisher on {name}"), e))?;
        let notifier = notifier_beside(node, name, spec)?;
        Ok(Outlet {
            name: name.to_string(),
            publisher,
            notifier,
        })
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Writes `value` into a loaned sample, sends it, then notifies the
    /// listeners. Returns the number of subscribers it reached.
    ///
    /// Errors: no sample could be loaned, or the send failed. A failed
    /// notification is not an error (subscribers still get the sample on
    /// their next wake).
    pub fn send(&self, value: &T) -> Result<usize, IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| IpcError::new(format!("loan on {}", self.name), e))?;
        let n = sample
            .write_payload(*value)
            .send()
            .map_err(|e| IpcError::new(format!("send on {}", self.name), e))?;
        let _ = self.notifier.notify();
        Ok(n)
    }
}

/// A subscriber with the listener beside it: [`Inlet`] for fixed-size
/// structs, [`FrameInlet`] for frames.
pub struct Subscribed<P, H>
where
    P: fmt::Debug + IceoryxSend + ?Sized + 'static,
    H: fmt::Debug + ZeroCopySend,
{
    name: String,
    subscriber: Subscriber<Ipc, P, H>,
    listener: Listener<Ipc>,
}

/// Subscriber of one fixed-size struct per sample, with its listener.
pub type Inlet<T> = Subscribed<T, ()>;

/// Subscriber of frames with its listener.
pub type FrameInlet = Subscribed<[u8], FrameHeader>;

impl<P, H> Subscribed<P, H>
where
    P: fmt::Debug + IceoryxSend + ?Sized + 'static,
    H: fmt::Debug + ZeroCopySend,
{
    /// A subscriber on `service` (topic `name`, queue `spec.queue`) and a
    /// listener on the event service beside it; `what` names the
    /// subscriber in errors.
    fn subscribe(
        node: &Node<Ipc>,
        service: PubSubFactory<Ipc, P, H>,
        name: &str,
        spec: &TopicSpec,
        what: &str,
    ) -> Result<Self, IpcError> {
        let subscriber = service
            .subscriber_builder()
            .buffer_size(spec.queue)
            .create()
            .map_err(|e| IpcError::new(format!("create {what} on {name}"), e))?;
        Ok(Subscribed {
            name: name.to_string(),
            subscriber,
            listener: listener_beside(node, name, spec)?,
        })
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The listener, to attach to a `WaitSet`.
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Consumes the pending notifications (call when the `WaitSet` reports
    /// this listener, before receiving).
    pub fn drain_events(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// Sleeps until the publisher announces a sample or `timeout` passes
    /// (for a single-input loop that needs no `WaitSet`), consuming the
    /// notifications; returns early on a signal.
    pub fn wait(&self, timeout: Duration) {
        let _ = self.listener.timed_wait(|_| {}, timeout);
    }
}

impl<T: ZeroCopySend + Copy + fmt::Debug + 'static> Inlet<T> {
    /// A subscriber on service `name` with the bounds of `spec` (queue
    /// `spec.queue`), and a listener on the event service beside it.
    pub fn create(node: &Node<Ipc>, name: &str, spec: &TopicSpec) -> Result<Self, IpcError> {
        Self::subscribe(node, open_fixed::<T>(node, name, spec)?, name, spec, "subscriber")
    }

    /// The oldest queued sample's value, `None` when the queue is empty.
    ///
    /// Errors: iceoryx2 failed to receive (a broken connection).
    pub fn receive(&self) -> Result<Option<T>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::new(format!("receive on {}", self.name), e)),
        }
    }

    /// The newest queued value, discarding older ones; `None` when the
    /// queue is empty. Returns how many older values were discarded too.
    pub fn latest(&self) -> Result<Option<(T, usize)>, IpcError> {
        let mut newest = None;
        let mut discarded = 0;
        while let Some(v) = self.receive()? {
            if newest.replace(v).is_some() {
                discarded += 1;
            }
        }
        Ok(newest.map(|v| (v, discarded)))
    }
}

/// Publisher of frames with its notifier. Each frame is written by the
/// caller straight into the loaned shared memory.
pub struct FrameOutlet {
    name: String,
    publisher: Publisher<Ipc, [u8], FrameHeader>,
    notifier: Notifier<Ipc>,
    max_len: usize,
}

impl FrameOutlet {
    /// A frame publisher on service `name` with the bounds of `spec`
    /// ([`FRAMES`](crate::topics::FRAMES) for the camera frames) for frames of at most `max_len`
    /// bytes. The whole data segment ([`TopicSpec::reserved_bytes`]) is
    /// reserved now and never grows.
    pub fn create(node: &Node<Ipc>, name: &str, spec: &TopicSpec, max_len: usize) -> Result<Self, IpcError> {
        let service = open_frames(node, name, spec)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_len)
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(spec.publisher_loans)
            .create()
            .map_err(|e| IpcError::new(format!("create frame publisher on {name}"), e))?;
        let notifier = notifier_beside(node, name, spec)?;
        Ok(FrameOutlet {
            name: name.to_string(),
            publisher,
            notifier,
            max_len,
        })
    }

    /// Largest frame, bytes.
    pub fn max_len(&self) -> usize {
        self.max_len
    }

    /// Loans a sample of `header`'s minimum length, lets `fill` write the
    /// pixels into it, then sends it and notifies.
    ///
    /// `fill` gets the sample's bytes (previous contents unspecified) and
    /// must write every row; if it fails the sample is returned unsent and
    /// its error comes back as `Ok(Err(e))`. On success the result is
    /// `Ok(Ok(n))`, n = subscribers reached.
    ///
    /// Errors: the header does not describe a frame, it is larger than
    /// [`FrameOutlet::max_len`], no sample could be loaned, or the send failed.
    pub fn publish<E>(
        &self,
        header: FrameHeader,
        fill: impl FnOnce(&mut [u8]) -> Result<(), E>,
    ) -> Result<Result<usize, E>, IpcError> {
        let len = {
            let rows = header.height as usize;
            let bpp = crate::PixelFormat::from_code(header.format)
                .map(|f| f.bytes_per_pixel())
                .unwrap_or(0);
            if rows == 0 || bpp == 0 {
                0
            } else {
                header.stride as usize * (rows - 1) + header.width as usize * bpp
            }
        };
        header
            .meta(len)
            .map_err(|e| IpcError::new(format!("publish on {}", self.name), e))?;
        if len > self.max_len {
            return Err(IpcError::new(
                format!("publish on {}", self.name),
                format!("frame of {len} bytes exceeds the publisher's maximum {}", self.max_len),
            ));
        }
        let mut sample = self
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| IpcError::new(format!("loan on {}", self.name), e))?;
        *sample.user_header_mut() = header;
        // SAFETY: the payload lives in a shared-memory segment that the
        // kernel zero-filled when it was mapped and that is only ever
        // written with whole `u8` values, so every byte is an initialised
        // `u8` (any bit pattern is a valid `u8`). `fill` overwrites it.
        let mut sample = unsafe { sample.assume_init() };
        if let Err(e) = fill(sample.payload_mut()) {
            return Ok(Err(e));
        }
        let n = sample
            .send()
            .map_err(|e| IpcError::new(format!("send on {}", self.name), e))?;
        let _ = self.notifier.notify();
        Ok(Ok(n))
    }
}

impl FrameInlet {
    /// A frame subscriber on service `name` with the bounds of `spec`
    /// (queue 1 for [`FRAMES`](crate::topics::FRAMES): the newest frame replaces an unread one),
    /// and a listener beside it.
    pub fn create(node: &Node<Ipc>, name: &str, spec: &TopicSpec) -> Result<Self, IpcError> {
        Self::subscribe(node, open_frames(node, name, spec)?, name, spec, "frame subscriber")
    }

    /// The queued frame (borrowed from shared memory until dropped), `None`
    /// when none is queued. The queue holds one frame and a newer frame
    /// replaces an unread one, so this is always the newest; the frames it
    /// replaced show as gaps in [`FrameHeader::seq`].
    ///
    /// Errors: iceoryx2 failed to receive, e.g. the previous sample is still
    /// held (a subscriber may borrow one frame at a time).
    pub fn receive(&self) -> Result<Option<FrameSample>, IpcError> {
        self.subscriber
            .receive()
            .map_err(|e| IpcError::new(format!("receive on {}", self.name), e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topics::{LegStatus, DETECTIONS, FRAMES, LEGS};
    use crate::{Detection, PixelFormat};

    fn node(tag: &str) -> (Node<Ipc>, String) {
        let prefix = format!("ipc-test-{}-{tag}", std::process::id());
        let (n, _) = open_node(&format!("{prefix}/n"), None).unwrap();
        (n, prefix)
    }

    fn header(seq: u64, w: u32, h: u32) -> FrameHeader {
        FrameHeader {
            seq,
            timestamp_ns: seq + 1,
            width: w,
            height: h,
            stride: w * 3,
            format: PixelFormat::Rgb8 as u8,
            reserved: [0; 3],
        }
    }

    #[test]
    fn a_slow_frame_subscriber_gets_the_newest_frame() {
        let (n, p) = node("frames");
        let name = format!("{p}/frames");
        let inlet = FrameInlet::create(&n, &name, &FRAMES).unwrap();
        let outlet = FrameOutlet::create(&n, &name, &FRAMES, 4 * 2 * 3).unwrap();
        for seq in 0..5u64 {
            let r = outlet.publish(header(seq, 4, 2), |buf| {
                buf.fill(seq as u8);
                Ok::<(), ()>(())
            });
            assert_eq!(r.unwrap(), Ok(1), "reached the one subscriber");
        }
        // Five published, never read: the queue of one holds the newest.
        let s = inlet.receive().unwrap().expect("a frame");
        assert_eq!(s.user_header().seq, 4);
        assert!(s.payload().iter().all(|&b| b == 4) && s.payload().len() == 24);
        drop(s);
        assert!(inlet.receive().unwrap().is_none(), "no backlog");
    }

    #[test]
    fn frame_publisher_checks_sizes_and_returns_fill_errors() {
        let (n, p) = node("checks");
        let outlet = FrameOutlet::create(&n, &format!("{p}/frames"), &FRAMES, 100).unwrap();
        assert!(
            outlet.publish(header(0, 10, 10), |_| Ok::<(), ()>(())).is_err(),
            "300 B > 100 B"
        );
        let bad = FrameHeader {
            format: 9,
            ..header(0, 2, 2)
        };
        assert!(outlet.publish(bad, |_| Ok::<(), ()>(())).is_err());
        assert_eq!(
            outlet.publish(header(0, 2, 2), |_| Err("no pixels")).unwrap(),
            Err("no pixels")
        );
    }

    #[test]
    fn fixed_topics_keep_order_and_bound_the_queue() {
        let (n, p) = node("fixed");
        let name = format!("{p}/detections");
        let inlet = Inlet::<Detection>::create(&n, &name, &DETECTIONS).unwrap();
        let outlet = Outlet::<Detection>::create(&n, &name, &DETECTIONS).unwrap();
        for seq in 0..6u64 {
            outlet
                .send(&Detection {
                    seq,
                    ..Detection::default()
                })
                .unwrap();
        }
        // Queue of 4: the two oldest were overwritten (safe overflow), the
        // rest arrive in order.
        let got: Vec<u64> = std::iter::from_fn(|| inlet.receive().unwrap()).map(|d| d.seq).collect();
        assert_eq!(got, [2, 3, 4, 5]);
        // History 1 on `legs`: a late subscriber gets the last status at once.
        let legs = format!("{p}/legs");
        let out = Outlet::<LegStatus>::create(&n, &legs, &LEGS).unwrap();
        out.send(&LegStatus {
            battery_v: 14.5,
            ..LegStatus::default()
        })
        .unwrap();
        let late = Inlet::<LegStatus>::create(&n, &legs, &LEGS).unwrap();
        // The history is delivered on the publisher's next update.
        out.send(&LegStatus {
            battery_v: 14.0,
            ..LegStatus::default()
        })
        .unwrap();
        let v: Vec<f32> = std::iter::from_fn(|| late.receive().unwrap())
            .map(|s| s.battery_v)
            .collect();
        assert_eq!(v.last(), Some(&14.0));
        assert!(!v.is_empty());
    }

    #[test]
    fn monotonic_clock_advances() {
        let a = monotonic_ns();
        std::thread::sleep(Duration::from_millis(2));
        assert!(monotonic_ns() >= a + 2_000_000);
    }
}

/// How one wait of a stage's loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wake {
    /// The attached listener has events: take the new samples.
    Event,
    /// The timeout ran out (heartbeat or watchdog due).
    Timeout,
    /// SIGTERM or SIGINT: leave the loop.
    Stop,
}

/// Sleeps in `waitset` until the listener behind `guard` has events, the
/// `timeout` passes, or termination is requested: the one wait every
/// subscribing stage's loop makes.
///
/// Errors: the WaitSet failed (as text).
pub fn wait_once(
    waitset: &iceoryx2::waitset::WaitSet<Ipc>,
    guard: &iceoryx2::waitset::WaitSetGuard<'_, '_, Ipc>,
    timeout: Duration,
) -> Result<Wake, String> {
    let mut woke = false;
    let run = waitset.wait_and_process_once_with_timeout(
        |id| {
            woke |= id.has_event_from(guard);
            CallbackProgression::Continue
        },
        timeout,
    );
    match run {
        Ok(iceoryx2::waitset::WaitSetRunResult::TerminationRequest)
        | Ok(iceoryx2::waitset::WaitSetRunResult::Interrupt) => Ok(Wake::Stop),
        Ok(_) if woke => Ok(Wake::Event),
        Ok(_) => Ok(Wake::Timeout),
        Err(e) => Err(format!("waitset: {e:?}")),
    }
}
