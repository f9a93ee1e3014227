//! The stack's iceoryx2 service variant: `ipc::Service` with semaphore wake-ups.
//!
//! iceoryx2 0.10's `ipc::Service` wakes a listener with a datagram on a Unix-domain socket:
//! a notify is a `sendto`, a wake-up an `epoll_wait` and a `recvfrom`. iceoryx2 builds a
//! service from concepts, and ships a semaphore event in shared memory among them
//! (`iceoryx2-cal` `event::SemaphoreShmCountingBitSet`): a notify is a `futex` wake, a wake-up
//! a `futex` wait (latency-anchors.md §3 measured its hop at 1.5× a bare futex's, against
//! 2.5× for the socket). Every other concept is `ipc::Service`'s, so storage, dead-node
//! cleanup and crash semantics are iceoryx2's own. What the semaphore lacks — a descriptor
//! and a real timed wait — [`crate::Wake`] supplies.

use core::fmt::Debug;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    arc_sync_policy, bag, dynamic_storage, event, hash, monitoring, reactor,
    resizable_shared_memory, serialize, shared_memory, static_storage, zero_copy_connection,
};

/// iceoryx2's `ipc::Service` in every concept but the event (its definition in
/// `iceoryx2/src/service/ipc.rs`, 0.10.0, with `Event` replaced).
#[derive(Debug, Clone)]
pub struct Ipc {}

impl iceoryx2::service::Service for Ipc {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = event::SemaphoreShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<Ipc> for Ipc {}
