//! Service names and the one place every service is built, so that every process opens it
//! with identical settings: latest-value semantics (subscriber buffer 1, safe overflow — a
//! slow or dead subscriber never blocks a publisher), history 1 so late joiners and restarted
//! processes read the last value.

use super::{Header, WIRE_VERSION, Wire};
use crate::Wake;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rtflight_laws::schedule::Role;
use std::fmt;

/// Publisher port of a payload.
pub type Pub<T> = Publisher<crate::Ipc, T, ()>;
/// Subscriber port of a payload.
pub type Sub<T> = Subscriber<crate::Ipc, T, ()>;

/// An IPC set-up failure, with the service it concerns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcError {
    /// The service name.
    pub service: String,
    /// What failed.
    pub reason: String,
}

impl fmt::Display for IpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "iceoryx2 service {:?}: {}", self.service, self.reason)
    }
}

impl std::error::Error for IpcError {}

fn ipc_err(service: &str, what: &str, e: impl fmt::Debug) -> IpcError {
    IpcError {
        service: service.to_owned(),
        reason: format!("{what}: {e:?}"),
    }
}

/// The name of service `suffix` of `vehicle`: `rtflight/<vehicle>/v1/<suffix>`.
pub fn service_name(vehicle: &str, suffix: &str) -> String {
    format!("rtflight/{vehicle}/v{WIRE_VERSION}/{suffix}")
}

/// Service suffix of the per-role progress topic.
pub fn progress_suffix(role: Role) -> String {
    format!("progress/{}", role.name())
}

/// Service suffix of the flight logger's lockstep progress: the last step it has received
/// (everything published before it is out of its receive queues).
pub const LOGGER_PROGRESS: &str = "progress/logger";

/// Service suffix of the per-role status topic.
pub fn status_suffix(role: Role) -> String {
    format!("status/{}", role.name())
}

/// Service suffix of the wake-up event of `role`: publishers of the topics `role` consumes
/// notify it after sending (PX4's uORB callbacks, in iceoryx2 terms).
pub fn wake_suffix(role: Role) -> String {
    format!("wake/{}", role.name())
}

/// Most subscribers of a service every process reads (supervisor state, status, heartbeats:
/// every supervised process and its spare, the logger, the launcher, ground-station
/// endpoints, `rtflight top` instances).
pub const MAX_SUBSCRIBERS: usize = 32;
/// Most subscribers of a data topic: its consumer stages (two at most, but for the vehicle
/// status every process reads), each with its spare and a dead one not yet cleaned up, the
/// flight logger and a restarted one, two ground-station endpoints, and room for tools and
/// tests. Every send and every reclaim of returned samples walks all the slots, so a data
/// topic does not get [`MAX_SUBSCRIBERS`]: with 32, iceoryx2's send and reclaim were a
/// quarter of the mixer's instructions (callgrind).
pub const DATA_SUBSCRIBERS: usize = 16;
/// Most publishers of one topic: the live one, its spare, and a dead one not yet cleaned up.
pub const MAX_PUBLISHERS: usize = 3;
/// How many departed publishers a subscriber keeps (iceoryx2's expired connections), each
/// until its undelivered samples are read: every publisher the service admits may leave
/// between two drains, and no fewer than a subscriber may borrow (iceoryx2's default of 2,
/// the runtime's copy-out `Input` holds none for long). iceoryx2's default of 128 makes
/// every receive and every `has_samples` of an empty subscriber scan 131 connection slots:
/// the largest user-space cost of a lockstep pass (callgrind: `Receiver::receive` and
/// `has_chunks`, 40 % of the plant's instructions).
pub const EXPIRED_CONNECTIONS: usize = MAX_PUBLISHERS;
/// Samples a subscriber holds at once: one. Every receive of the stack copies the sample out
/// and drops it before the next (the runtime's `Input`, the logger, the launcher), and each
/// borrow a subscriber may hold costs every publisher of the service a slot per subscriber
/// (iceoryx2 sizes a data segment as subscribers × (buffer + borrowed) + history + loaned).
pub const MAX_BORROWED: usize = 1;
/// Samples a publisher loans at once: one (loaned, written, sent).
pub const MAX_LOANED: usize = 1;

/// How a publish-subscribe service is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Most subscribers.
    pub max_subscribers: usize,
    /// Receive queue of an ordinary subscriber.
    pub buffer: usize,
    /// The longest receive queue a subscriber may ask for (the flight logger's). It sizes every
    /// publisher's data segment: max subscribers × (this + 2) samples.
    pub max_buffer: usize,
    /// Samples a late joiner receives.
    pub history: usize,
}

impl Shape {
    /// Latest-value topics: a buffer of 1 (the newest sample wins), history 1.
    pub const LATEST_VALUE: Shape = Shape {
        max_subscribers: MAX_SUBSCRIBERS,
        buffer: 1,
        max_buffer: 1,
        history: 1,
    };
    /// The data topics: latest-value for the stages, and a queue of [`LOG_QUEUE`] samples for
    /// the flight logger, which records every sample.
    pub const TOPIC: Shape = Shape {
        max_subscribers: DATA_SUBSCRIBERS,
        max_buffer: LOG_QUEUE,
        ..Shape::LATEST_VALUE
    };
    /// The data topic every process reads (vehicle status): [`MAX_SUBSCRIBERS`].
    pub const TOPIC_READ_BY_ALL: Shape = Shape {
        max_buffer: LOG_QUEUE,
        ..Shape::LATEST_VALUE
    };
    /// Lockstep progress, sent by every role at every step: read by the plant's barrier
    /// (and the logger's by its gate), and with an active standby in the stack by each
    /// consumer of a replicated producer (two consumer roles, each with its two replicas, a
    /// joiner and a dead one): still few slots to walk.
    pub const PROGRESS: Shape = Shape {
        max_subscribers: 12,
        ..Shape::LATEST_VALUE
    };
    /// Event streams (failsafe transitions): a queue, so no transition is lost between two
    /// reads of the supervisor; no history.
    pub const QUEUE: Shape = Shape {
        max_subscribers: 4,
        buffer: 64,
        max_buffer: 64,
        history: 0,
    };
    /// Large latest-value messages read by the supervisor and one peer (checkpoints, the
    /// fault plan): few subscribers, since each costs the publisher a slot of locked memory.
    pub const FEW_READERS: Shape = Shape {
        max_subscribers: 4,
        buffer: 1,
        max_buffer: 1,
        history: 1,
    };
}

/// The flight logger's receive queue per data topic [samples]: in real time it drains every
/// 10 ms (8 steps at 800 Hz: 80 ms of slack), in lockstep the plant holds the flight while the
/// logger is more than [`LOG_LAG_STEPS`] behind (checked every 16 steps: 48 at most), so no
/// sample is lost to the queue. It sizes every data topic's segments (iceoryx2 reserves it
/// for every subscriber slot): 128 cost each control process 3 MB of locked memory more.
pub const LOG_QUEUE: usize = 64;
/// Lockstep: how many steps the logger may trail the plant before the plant waits for it.
pub const LOG_LAG_STEPS: u64 = 32;

/// Opens (or creates) the publish-subscribe service `suffix` of `vehicle` for payload `T`, in
/// service variant `S` (the stack's [`crate::Ipc`]; the raw baselines of `bench latency` open
/// the same services in iceoryx2's own `ipc::Service`).
pub fn open_pubsub<T: Wire, S: iceoryx2::service::Service>(
    node: &Node<S>,
    vehicle: &str,
    suffix: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>, IpcError> {
    let name = service_name(vehicle, suffix);
    let service_name =
        ServiceName::new(&name).map_err(|e| ipc_err(&name, "invalid service name", e))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(T::SHAPE.max_subscribers)
        .max_nodes(T::SHAPE.max_subscribers + 16)
        .history_size(T::SHAPE.history)
        .subscriber_max_buffer_size(T::SHAPE.max_buffer)
        .subscriber_max_borrowed_samples(MAX_BORROWED)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| ipc_err(&name, "open or create publish-subscribe service", e))
}

/// A publisher of `T` on `suffix`.
pub fn publisher<T: Wire>(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    suffix: &str,
) -> Result<Pub<T>, IpcError> {
    let service = open_pubsub::<T, _>(node, vehicle, suffix)?;
    service
        .publisher_builder()
        .max_loaned_samples(MAX_LOANED)
        .create()
        .map_err(|e| ipc_err(&service_name(vehicle, suffix), "create publisher", e))
}

/// A subscriber of `T` on `suffix`.
pub fn subscriber<T: Wire>(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    suffix: &str,
) -> Result<Sub<T>, IpcError> {
    queue_subscriber(node, vehicle, suffix, T::SHAPE.buffer)
}

/// A subscriber of `T` on `suffix` with a receive queue of `buffer` samples (at most the
/// shape's `max_buffer`): the flight logger's, which must see every sample.
pub fn queue_subscriber<T: Wire>(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    suffix: &str,
    buffer: usize,
) -> Result<Sub<T>, IpcError> {
    let service = open_pubsub::<T, _>(node, vehicle, suffix)?;
    service
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| ipc_err(&service_name(vehicle, suffix), "create subscriber", e))
}

/// The largest event id of a wake-up service: 0, a wake-up carries no id. Every drain of a
/// listener swaps each id's counter in shared memory; with iceoryx2's default of 255 that
/// was 256 atomic swaps per wake-up, the largest user-space cost of a lockstep step (perf).
pub const WAKE_EVENT_ID_MAX: usize = 0;

/// Opens (or creates) the wake-up event service `suffix` of `vehicle` in variant `S` (see
/// [`open_pubsub`]).
pub fn open_event<S: iceoryx2::service::Service>(
    node: &Node<S>,
    vehicle: &str,
    suffix: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, IpcError> {
    let name = service_name(vehicle, suffix);
    let service_name =
        ServiceName::new(&name).map_err(|e| ipc_err(&name, "invalid service name", e))?;
    node.service_builder(&service_name)
        .event()
        .event_id_max_value(WAKE_EVENT_ID_MAX)
        .max_notifiers(32)
        .max_listeners(4)
        .max_nodes(64)
        .open_or_create()
        .map_err(|e| ipc_err(&name, "open or create event service", e))
}

/// The wake-up listener of `role`.
pub fn wake_listener(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    role: Role,
) -> Result<Listener<crate::Ipc>, IpcError> {
    let suffix = wake_suffix(role);
    open_event(node, vehicle, &suffix)?
        .listener_builder()
        .create()
        .map_err(|e| ipc_err(&service_name(vehicle, &suffix), "create listener", e))
}

/// The wake-up of `role`, to wait on.
pub fn wake(node: &Node<crate::Ipc>, vehicle: &str, role: Role) -> Result<Wake, IpcError> {
    let listener = wake_listener(node, vehicle, role)?;
    Wake::new(listener).map_err(|e| IpcError {
        service: service_name(vehicle, &wake_suffix(role)),
        reason: e.reason,
    })
}

/// A notifier that wakes `role`.
pub fn wake_notifier(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    role: Role,
) -> Result<Notifier<crate::Ipc>, IpcError> {
    let suffix = wake_suffix(role);
    open_event(node, vehicle, &suffix)?
        .notifier_builder()
        .create()
        .map_err(|e| ipc_err(&service_name(vehicle, &suffix), "create notifier", e))
}

/// Sends `value` (zero-copy: loaned, written in place, sent); returns the subscribers reached.
pub fn send<T: Wire, S: iceoryx2::service::Service>(
    publisher: &Publisher<S, T, ()>,
    header: Header,
    value: &T::Value,
) -> Result<usize, iceoryx2::port::SendError> {
    send_payload(publisher, T::encode(header, value))
}

/// Sends an encoded payload.
pub fn send_payload<T: Wire, S: iceoryx2::service::Service>(
    publisher: &Publisher<S, T, ()>,
    payload: T,
) -> Result<usize, iceoryx2::port::SendError> {
    let sample = publisher
        .loan_uninit()
        .map_err(iceoryx2::port::SendError::LoanError)?;
    sample.write_payload(payload).send()
}

/// File-name prefix of every shared-memory resource of `vehicle`'s stack: each vehicle is its
/// own iceoryx2 domain, and its files are recognisable in `/dev/shm` and the iceoryx2 root.
pub fn shm_prefix(vehicle: &str) -> String {
    format!("iox2_rtf_{vehicle}_")
}

/// A vehicle's files in `/dev/shm`, by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShmFiles {
    /// Every file of the vehicle's domain.
    All,
    /// Only iceoryx2's one persistent management file (it outlives every node by design).
    Management,
    /// Every file but the management one: what a finished stack must not leave behind.
    Resources,
}

/// The names of `vehicle`'s files in `/dev/shm` of kind `which` (none when `/dev/shm` cannot
/// be read).
pub fn shm_files(vehicle: &str, which: ShmFiles) -> Vec<String> {
    let prefix = shm_prefix(vehicle);
    let Ok(dir) = std::fs::read_dir("/dev/shm") else {
        return Vec::new();
    };
    dir.flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.starts_with(&prefix))
        .filter(|name| {
            let management = name.ends_with("global_mgmt");
            match which {
                ShmFiles::All => true,
                ShmFiles::Management => management,
                ShmFiles::Resources => !management,
            }
        })
        .collect()
}

/// Removes `vehicle`'s files in `/dev/shm` of kind `which` (a test's or a benchmark's unique
/// vehicle, once every node of it is gone).
pub fn remove_shm_files(vehicle: &str, which: ShmFiles) {
    for name in shm_files(vehicle, which) {
        let _ = std::fs::remove_file(std::path::Path::new("/dev/shm").join(name));
    }
}

/// Removes `vehicle`'s iceoryx2 management file once no node of the vehicle is left (alive or
/// dead): what a finished `rtflight fly` leaves behind otherwise. `true` if it was removed.
pub fn remove_management_file_if_unused(vehicle: &str) -> bool {
    let Ok(config) = iceoryx_config(vehicle) else {
        return false;
    };
    let mut nodes = 0usize;
    let listed = Node::<crate::Ipc>::list(&config, |_| {
        nodes += 1;
        CallbackProgression::Continue
    });
    if listed.is_err() || nodes > 0 {
        return false;
    }
    remove_shm_files(vehicle, ShmFiles::Management);
    true
}

/// Where iceoryx2 keeps its metadata (service and node descriptions) when `/dev/shm` is there:
/// on tmpfs. iceoryx2's default, the system temp directory, is a disk here, and it fsyncs
/// every file it writes there — about 40 fsyncs per process start, some 40 ms of a restart
/// (measured with strace on this VM).
pub const ICEORYX_ROOT: &str = "/dev/shm/rtflight-iceoryx2/";

/// The iceoryx2 configuration of `vehicle`'s stack (the default with the vehicle's prefix
/// and its metadata on tmpfs).
pub fn iceoryx_config(vehicle: &str) -> Result<iceoryx2::config::Config, IpcError> {
    let prefix = shm_prefix(vehicle);
    let mut config = iceoryx2::config::Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| ipc_err(&prefix, "invalid shared-memory prefix", e))?;
    if std::path::Path::new("/dev/shm").is_dir() {
        let root = Path::new(ICEORYX_ROOT.as_bytes())
            .map_err(|e| ipc_err(ICEORYX_ROOT, "invalid iceoryx2 root path", e))?;
        config.global.set_root_path(&root);
    }
    // Dead nodes are cleaned up explicitly (`try_cleanup_dead_nodes`): by the supervisor on
    // every death and at start, and by a process started by hand. Left to iceoryx2, every node
    // creation and every service open of a restarted process would sweep the dead node of
    // its predecessor again — 20–45 ms of a restart on this VM. A node that ends cleanly
    // still sweeps on its way out, so an orphaned stack leaves nothing behind.
    config.global.node.cleanup_dead_nodes_on_creation = false;
    config.global.service.cleanup_dead_nodes_on_open = false;
    config
        .defaults
        .publish_subscribe
        .subscriber_expired_connection_buffer = EXPIRED_CONNECTIONS;
    Ok(config)
}

/// A node of `vehicle`'s stack named `name`. Signals are left to the caller (the processes
/// handle SIGTERM/SIGINT themselves, so a stop request is never swallowed).
pub fn create_node(vehicle: &str, name: &str) -> Result<Node<crate::Ipc>, IpcError> {
    create_node_of::<crate::Ipc>(vehicle, name)
}

/// A node of `vehicle`'s domain in service variant `S` (see [`open_pubsub`]).
pub fn create_node_of<S: iceoryx2::service::Service>(
    vehicle: &str,
    name: &str,
) -> Result<Node<S>, IpcError> {
    let config = iceoryx_config(vehicle)?;
    let node_name = NodeName::new(name).map_err(|e| ipc_err(name, "invalid node name", e))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|e| ipc_err(name, "create node", e))
}

/// Largest telemetry snapshot (serialised histograms of one process) [bytes]: a process with
/// more inputs than any stage has, after an hour with every bucket of wide latency ranges
/// filled, needs 94 KB (the runtime's `telemetry` tests; an hour's real snapshots are a
/// fraction of that); a larger one is not sent, and said once.
pub const MAX_TELEMETRY_BYTES: usize = 128 * 1024;
/// Most subscribers of a telemetry service (the launcher and two `rtflight top`s): each one
/// costs the publisher two slots of [`MAX_TELEMETRY_BYTES`] of locked shared memory.
pub const MAX_TELEMETRY_SUBSCRIBERS: usize = 3;

/// Publisher of a byte slice (telemetry snapshots).
pub type BytesPub = Publisher<crate::Ipc, [u8], ()>;
/// Subscriber of a byte slice.
pub type BytesSub = Subscriber<crate::Ipc, [u8], ()>;

fn open_bytes(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    suffix: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<crate::Ipc, [u8], ()>,
    IpcError,
> {
    let name = service_name(vehicle, suffix);
    let service_name =
        ServiceName::new(&name).map_err(|e| ipc_err(&name, "invalid service name", e))?;
    node.service_builder(&service_name)
        .publish_subscribe::<[u8]>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_TELEMETRY_SUBSCRIBERS)
        .max_nodes(MAX_TELEMETRY_SUBSCRIBERS + 8)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(MAX_BORROWED)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| ipc_err(&name, "open or create publish-subscribe service", e))
}

/// Service suffix of the per-role telemetry (histogram snapshots).
pub fn telemetry_suffix(role: Role) -> String {
    format!("telemetry/{}", role.name())
}

/// The telemetry publisher of `role`.
pub fn telemetry_publisher(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    role: Role,
) -> Result<BytesPub, IpcError> {
    let suffix = telemetry_suffix(role);
    open_bytes(node, vehicle, &suffix)?
        .publisher_builder()
        .initial_max_slice_len(MAX_TELEMETRY_BYTES)
        .max_loaned_samples(MAX_LOANED)
        .create()
        .map_err(|e| ipc_err(&service_name(vehicle, &suffix), "create publisher", e))
}

/// A telemetry subscriber of `role`.
pub fn telemetry_subscriber(
    node: &Node<crate::Ipc>,
    vehicle: &str,
    role: Role,
) -> Result<BytesSub, IpcError> {
    let suffix = telemetry_suffix(role);
    open_bytes(node, vehicle, &suffix)?
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| ipc_err(&service_name(vehicle, &suffix), "create subscriber", e))
}

/// Sends `bytes` (at most [`MAX_TELEMETRY_BYTES`]).
pub fn send_bytes(publisher: &BytesPub, bytes: &[u8]) -> Result<usize, iceoryx2::port::SendError> {
    let sample = publisher
        .loan_slice_uninit(bytes.len())
        .map_err(iceoryx2::port::SendError::LoanError)?;
    sample.write_from_slice(bytes).send()
}

#[cfg(test)]
mod tests {
    use super::{DATA_SUBSCRIBERS, MAX_SUBSCRIBERS, Shape, ShmFiles, remove_shm_files, shm_files};
    use crate::{Imu, MotorCommands, Progress, VehicleStatus, Wire};
    use rtflight_laws::schedule::{Role, Topic};

    /// A consumer process at its worst: the live one, its spare, and a dead one the
    /// supervisor has not cleaned up yet.
    const PER_CONSUMER: usize = 3;
    /// The flight logger and a restarted one, and two ground-station endpoints.
    const OBSERVERS: usize = 2 + 2;

    #[test]
    fn every_topic_has_a_slot_for_each_subscriber_it_can_have() {
        for topic in Topic::ALL {
            let stages = Role::ALL
                .iter()
                .filter(|r| r.inputs().iter().any(|i| i.topic == topic))
                .count();
            let worst = PER_CONSUMER * stages + OBSERVERS;
            let slots = if topic == Topic::VehicleStatus {
                // Every supervised process reads it, and the launcher.
                PER_CONSUMER * Role::ALL.len() + OBSERVERS + 1
            } else {
                worst
            };
            let room = if topic == Topic::VehicleStatus {
                MAX_SUBSCRIBERS
            } else {
                DATA_SUBSCRIBERS
            };
            assert!(
                slots <= room,
                "{topic:?}: {slots} subscribers, {room} slots"
            );
        }
        assert_eq!(VehicleStatus::SHAPE, Shape::TOPIC_READ_BY_ALL);
        assert_eq!(VehicleStatus::SHAPE.max_subscribers, MAX_SUBSCRIBERS);
        assert_eq!(Imu::SHAPE, Shape::TOPIC);
        assert_eq!(MotorCommands::SHAPE.max_subscribers, DATA_SUBSCRIBERS);
        // The plant's barrier and the logger's gate read progress; nobody else.
        assert_eq!(Progress::SHAPE, Shape::PROGRESS);
        const { assert!(Progress::SHAPE.max_subscribers >= 2) };
    }

    #[test]
    fn a_vehicles_shm_files_are_told_apart_by_kind_and_removed_by_kind() {
        let vehicle = format!("tshmfiles{}", std::process::id());
        let other = format!("{vehicle}x");
        let dir = std::path::Path::new("/dev/shm");
        let names = [
            format!("iox2_rtf_{vehicle}_global_mgmt"),
            format!("iox2_rtf_{vehicle}_abc.service"),
            format!("iox2_rtf_{other}_abc.service"),
        ];
        for n in &names {
            std::fs::write(dir.join(n), b"").unwrap_or_else(|e| panic!("{n}: {e}"));
        }
        assert_eq!(
            shm_files(&vehicle, ShmFiles::Management),
            [names[0].clone()]
        );
        assert_eq!(shm_files(&vehicle, ShmFiles::Resources), [names[1].clone()]);
        assert_eq!(
            shm_files(&vehicle, ShmFiles::All).len(),
            2,
            "not the other vehicle's"
        );
        remove_shm_files(&vehicle, ShmFiles::Resources);
        assert_eq!(shm_files(&vehicle, ShmFiles::All), [names[0].clone()]);
        remove_shm_files(&vehicle, ShmFiles::All);
        assert!(shm_files(&vehicle, ShmFiles::All).is_empty());
        assert_eq!(shm_files(&other, ShmFiles::All), [names[2].clone()]);
        remove_shm_files(&other, ShmFiles::All);
    }
}
