//! Allocation accounting: the global allocator of every binary that links this
//! crate counts live bytes, so the fuzzer can tell how much one input made the
//! core allocate.
//!
//! While [armed](arm), an allocation that would take the live total past
//! [`HARD_LIMIT`] is not served: the allocating thread records the request and
//! parks, and the fuzzer's watchdog saves the input and exits. Unarmed, the
//! allocator only counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::backtrace::Backtrace;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// Live bytes beyond which an armed allocation parks its thread (2 GiB).
pub const HARD_LIMIT: usize = 2 << 30;

/// Single allocations at least this large (64 MiB) have their backtrace taken
/// while armed, to say where an oversized allocation came from.
pub const TRACE_THRESHOLD: usize = 64 << 20;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LARGEST: AtomicUsize = AtomicUsize::new(0);
static ARMED: AtomicBool = AtomicBool::new(false);
static OVER_LIMIT: AtomicUsize = AtomicUsize::new(0);
static LARGEST_TRACE: Mutex<Option<(usize, Backtrace)>> = Mutex::new(None);

thread_local! {
    static IN_HOOK: Cell<bool> = const { Cell::new(false) };
    static EXEMPT: Cell<bool> = const { Cell::new(false) };
}

/// Exempts the calling thread (the watchdog) from the hard limit.
pub fn exempt_this_thread() {
    EXEMPT.with(|e| e.set(true));
}

/// The counting allocator (over [`System`]).
pub struct CountingAlloc;

impl CountingAlloc {
    fn on_alloc(size: usize) {
        let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
        PEAK.fetch_max(live, Ordering::Relaxed);
        if !ARMED.load(Ordering::Relaxed) {
            return;
        }
        let previous = LARGEST.fetch_max(size, Ordering::Relaxed);
        if live > HARD_LIMIT && OVER_LIMIT.load(Ordering::SeqCst) == 0 && !EXEMPT.with(Cell::get) {
            // The request is not served: take it off the count.
            LIVE.fetch_sub(size, Ordering::Relaxed);
            OVER_LIMIT.store(size, Ordering::SeqCst);
            // Park: the watchdog saves the input and ends the process.
            loop {
                std::thread::sleep(Duration::from_secs(1));
            }
        }
        if size >= TRACE_THRESHOLD && size > previous {
            let outer = IN_HOOK.with(|h| h.replace(true));
            if !outer {
                let trace = Backtrace::force_capture();
                if let Ok(mut slot) = LARGEST_TRACE.lock() {
                    *slot = Some((size, trace));
                }
                IN_HOOK.with(|h| h.set(false));
            }
        }
    }
}

// SAFETY: every method forwards to `System` with the caller's layout and pointer.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::on_alloc(layout.size());
        System.alloc(layout)
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::on_alloc(layout.size());
        System.alloc_zeroed(layout)
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        System.dealloc(ptr, layout)
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            Self::on_alloc(new_size - layout.size());
            LARGEST.fetch_max(new_size, Ordering::Relaxed);
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        System.realloc(ptr, layout, new_size)
    }
}

/// What one input allocated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Usage {
    /// Most bytes live at once above what was live before the input.
    pub peak: usize,
    /// Largest single allocation.
    pub largest: usize,
}

/// Starts accounting for one input (and enables the hard limit).
pub fn arm() -> usize {
    let live = LIVE.load(Ordering::Relaxed);
    PEAK.store(live, Ordering::Relaxed);
    LARGEST.store(0, Ordering::Relaxed);
    if let Ok(mut slot) = LARGEST_TRACE.lock() {
        *slot = None;
    }
    ARMED.store(true, Ordering::SeqCst);
    live
}

/// Ends accounting for the input started with [`arm`] (which returned `base`).
pub fn disarm(base: usize) -> Usage {
    ARMED.store(false, Ordering::SeqCst);
    Usage {
        peak: PEAK.load(Ordering::Relaxed).saturating_sub(base),
        largest: LARGEST.load(Ordering::Relaxed),
    }
}

/// The size of the request that hit [`HARD_LIMIT`], if one did.
pub fn over_limit() -> Option<usize> {
    match OVER_LIMIT.load(Ordering::SeqCst) {
        0 => None,
        n => Some(n),
    }
}

/// Where the largest allocation (at least [`TRACE_THRESHOLD`]) of the current
/// or last input was made: the first rovmap frames of its backtrace.
pub fn largest_allocation_site() -> Option<String> {
    let slot = LARGEST_TRACE.lock().ok()?;
    let (size, trace) = slot.as_ref()?;
    Some(format!("{size} bytes at {}", crate::runner::rovmap_frames(&trace.to_string())))
}
