//! An iceoryx2 service flavour for the real-time loop.
//!
//! [`RtIpc`] is `iceoryx2::service::ipc::Service` in everything that crosses
//! the process boundary (shared memory, static and dynamic storage, events,
//! naming), so processes using either flavour, or another language's
//! bindings, talk to each other unchanged. It differs in one thing inside
//! the process: iceoryx2 0.10 wraps the state of every loaned sample in a
//! fresh `Rc` (`ArcThreadSafetyPolicy`), one heap allocation per sample
//! published. Here that reference-counted box comes from a fixed pool of
//! blocks owned by the thread, allocated once when the thread opens its first
//! port, so publishing allocates nothing (`tests/transport_allocation.rs`).
//!
//! The pool holds [`BLOCKS`] blocks of [`BLOCK_SIZE`] bytes. A value that
//! does not fit a block, or a request when the pool is empty, falls back to
//! the heap (and the allocation test would see it). Blocks are never freed:
//! the pool outlives every box taken from it, also during thread exit.

use core::cell::{Cell, RefCell};
use core::fmt::Debug;
use core::ops::Deref;
use core::ptr::NonNull;
use std::alloc::Layout;

use iceoryx2::service::internal::ServiceInternal;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::arc_sync_policy::{ArcSyncPolicy, ArcSyncPolicyCreationError, LockGuard};
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

/// Bytes per pool block.
pub const BLOCK_SIZE: usize = 256;
/// Blocks per thread.
pub const BLOCKS: usize = 256;
const BLOCK_ALIGN: usize = 64;

#[repr(C, align(64))]
struct Block([u8; BLOCK_SIZE]);

/// A thread's pool: `'static` storage (leaked on purpose) and its free list.
struct Pool {
    blocks: &'static mut [Block],
    free: Vec<u16>,
}

impl Pool {
    fn new() -> Self {
        let blocks: Vec<Block> = (0..BLOCKS).map(|_| Block([0; BLOCK_SIZE])).collect();
        Self {
            blocks: Box::leak(blocks.into_boxed_slice()),
            free: (0..BLOCKS as u16).rev().collect(),
        }
    }
}

thread_local! {
    static POOL: RefCell<Option<Pool>> = const { RefCell::new(None) };
}

/// A block from this thread's pool, if the pool has one.
fn take_block() -> Option<(NonNull<u8>, u16)> {
    POOL.try_with(|pool| {
        let mut pool = pool.borrow_mut();
        let pool = pool.get_or_insert_with(Pool::new);
        let index = pool.free.pop()?;
        let ptr = NonNull::from(&mut pool.blocks[usize::from(index)]).cast::<u8>();
        Some((ptr, index))
    })
    .ok()
    .flatten()
}

/// Returns a block to this thread's pool (after thread exit it stays taken).
fn give_block(index: u16) {
    let _ = POOL.try_with(|pool| {
        if let Some(pool) = pool.borrow_mut().as_mut() {
            // Never grows: the list had room for every block.
            if pool.free.len() < pool.free.capacity() {
                pool.free.push(index);
            }
        }
    });
}

const FROM_HEAP: u16 = u16::MAX;

struct RcBox<T> {
    count: Cell<usize>,
    /// Pool index, or [`FROM_HEAP`].
    origin: u16,
    value: T,
}

/// A single-threaded reference-counted box whose memory comes from the
/// thread's pool; the `ArcThreadSafetyPolicy` of [`RtIpc`].
pub struct PooledRc<T> {
    ptr: NonNull<RcBox<T>>,
}

impl<T> PooledRc<T> {
    fn inner(&self) -> &RcBox<T> {
        // SAFETY: `ptr` points to a live `RcBox` while any handle exists.
        unsafe { self.ptr.as_ref() }
    }
}

impl<T> Clone for PooledRc<T> {
    fn clone(&self) -> Self {
        let count = &self.inner().count;
        count.set(count.get() + 1);
        Self { ptr: self.ptr }
    }
}

impl<T> Drop for PooledRc<T> {
    fn drop(&mut self) {
        let count = &self.inner().count;
        count.set(count.get() - 1);
        if count.get() > 0 {
            return;
        }
        let origin = self.inner().origin;
        // SAFETY: the last handle: nobody else can reach the box. The value
        // is dropped before the block is handed back, and no pool borrow is
        // held meanwhile (the value may drop other pooled boxes).
        unsafe {
            if origin == FROM_HEAP {
                drop(Box::from_raw(self.ptr.as_ptr()));
            } else {
                core::ptr::drop_in_place(self.ptr.as_ptr());
                give_block(origin);
            }
        }
    }
}

impl<T: Debug> Debug for PooledRc<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_tuple("PooledRc")
            .field(&self.inner().value)
            .finish()
    }
}

impl<T: Send + Debug + Abandonable> Abandonable for PooledRc<T> {
    unsafe fn abandon_in_place(this: NonNull<Self>) {
        // SAFETY: the caller passes a valid handle that is not used again.
        let this = unsafe { this.as_ref() };
        let count = &this.inner().count;
        if count.get() == 1 {
            // The last handle: abandon the value, keep the block taken (as
            // `Rc` keeps its allocation when abandoned).
            let value = NonNull::from(&this.inner().value);
            unsafe { T::abandon_in_place(value) };
        } else {
            count.set(count.get() - 1);
        }
    }
}

/// The guard of [`PooledRc::lock`]: single-threaded, so a plain borrow.
pub struct PooledGuard<'parent, T>(&'parent T);

impl<T> Deref for PooledGuard<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.0
    }
}

impl<'parent, T: Send + Abandonable> LockGuard<'parent, T> for PooledGuard<'parent, T> {}

impl<T: Send + Debug + Abandonable> ArcSyncPolicy<T> for PooledRc<T> {
    type LockGuard<'parent>
        = PooledGuard<'parent, T>
    where
        Self: 'parent,
        T: 'parent;

    fn new(value: T) -> Result<Self, ArcSyncPolicyCreationError> {
        let layout = Layout::new::<RcBox<T>>();
        let fits = layout.size() <= BLOCK_SIZE && layout.align() <= BLOCK_ALIGN;
        let pooled = if fits { take_block() } else { None };
        let ptr = match pooled {
            Some((block, index)) => {
                let ptr = block.cast::<RcBox<T>>();
                // SAFETY: the block is free, large and aligned enough.
                unsafe {
                    ptr.as_ptr().write(RcBox {
                        count: Cell::new(1),
                        origin: index,
                        value,
                    })
                };
                ptr
            }
            None => NonNull::from(Box::leak(Box::new(RcBox {
                count: Cell::new(1),
                origin: FROM_HEAP,
                value,
            }))),
        };
        Ok(Self { ptr })
    }

    fn lock(&self) -> Self::LockGuard<'_> {
        PooledGuard(&self.inner().value)
    }
}

/// `ipc::Service` with pooled sample state (see the module docs).
#[derive(Debug, Clone)]
pub struct RtIpc {}

impl iceoryx2::service::Service for RtIpc {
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
    type Event = event::recommended::Ipc;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = PooledRc<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl ServiceInternal<RtIpc> for RtIpc {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU32, Ordering};
    use std::sync::Arc;

    #[derive(Debug)]
    struct Probe(u64, Arc<AtomicU32>);
    impl Drop for Probe {
        fn drop(&mut self) {
            self.1.fetch_add(1, Ordering::Relaxed);
        }
    }
    impl Abandonable for Probe {
        unsafe fn abandon_in_place(_this: NonNull<Self>) {}
    }

    #[derive(Debug)]
    struct Big([u8; 1024]);
    impl Abandonable for Big {
        unsafe fn abandon_in_place(_this: NonNull<Self>) {}
    }

    fn probe(v: u64) -> (PooledRc<Probe>, Arc<AtomicU32>) {
        let drops = Arc::new(AtomicU32::new(0));
        (
            PooledRc::new(Probe(v, Arc::clone(&drops))).expect("box"),
            drops,
        )
    }

    #[test]
    fn clones_share_and_the_last_drop_frees_once() {
        let (a, drops) = probe(1);
        let b = a.clone();
        assert_eq!(a.inner().origin, b.inner().origin);
        assert_ne!(a.inner().origin, FROM_HEAP);
        drop(a);
        assert_eq!(drops.load(Ordering::Relaxed), 0);
        drop(b);
        assert_eq!(drops.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn blocks_are_reused_and_oversized_values_use_the_heap() {
        let (first, _) = probe(7);
        let index = first.inner().origin;
        drop(first);
        let (second, _) = probe(8);
        assert_eq!(
            second.inner().origin,
            index,
            "the freed block comes back first"
        );
        assert_eq!((*second.lock()).0, 8);
        let big = PooledRc::new(Big([0; 1024])).expect("heap");
        assert_eq!(big.inner().origin, FROM_HEAP);
        assert_eq!((*big.lock()).0.len(), 1024);
    }

    #[test]
    fn an_exhausted_pool_falls_back_to_the_heap() {
        let held: Vec<_> = (0..BLOCKS as u64 + 3).map(|i| probe(i).0).collect();
        let from_heap = held
            .iter()
            .filter(|h| h.inner().origin == FROM_HEAP)
            .count();
        assert_eq!(from_heap, 3);
        drop(held);
        assert_ne!(probe(1).0.inner().origin, FROM_HEAP);
    }
}
