//! Allocation accounting: the global allocator of every binary that links this
//! crate counts live bytes, so the fuzzer can tell how much one input made the
//! core allocate.
//!
//! While [armed](arm), an allocation that would take the live total past
//! the [hard limit](set_hard_limit), or that the system cannot serve, is not served: the
//! allocating thread records the request and parks, and the fuzzer's watchdog
//! saves the input and exits (instead of the process aborting unsaved).
//! Unarmed, the allocator only counts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::backtrace::Backtrace;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// The default hard limit on live bytes (5 GiB: above the 4 GiB a single
/// MCAP string length can ask for, below what a CI machine can hold).
/// A failed allocation parks the thread too. Below this, the fuzzer only
/// reports inputs that allocate more than its soft limit.
pub const HARD_LIMIT: usize = 5 << 30;

static HARD: AtomicUsize = AtomicUsize::new(HARD_LIMIT);

/// Sets the hard limit on live bytes (see [`HARD_LIMIT`]).
pub fn set_hard_limit(bytes: usize) {
    HARD.store(bytes, Ordering::SeqCst);
}

/// The hard limit on live bytes in force.
pub fn hard_limit() -> usize {
    HARD.load(Ordering::SeqCst)
}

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
        // Plain loads first: the read-modify-writes are rarely needed.
        if live > PEAK.load(Ordering::Relaxed) {
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        if !ARMED.load(Ordering::Relaxed) {
            return;
        }
        if size > LARGEST.load(Ordering::Relaxed) {
            let previous = LARGEST.fetch_max(size, Ordering::Relaxed);
            if size >= TRACE_THRESHOLD && size > previous {
                Self::trace(size);
            }
        }
        if live > HARD.load(Ordering::Relaxed) {
            Self::stuck(size);
        }
    }

    /// Records the backtrace of an allocation of `size` bytes (not re-entrantly).
    fn trace(size: usize) {
        if IN_HOOK.with(|h| h.replace(true)) {
            return;
        }
        let trace = Backtrace::force_capture();
        if let Ok(mut slot) = LARGEST_TRACE.lock() {
            *slot = Some((size, trace));
        }
        IN_HOOK.with(|h| h.set(false));
    }

    /// Parks the fuzzing thread over the hard limit or on a failed allocation;
    /// the watchdog saves the input and ends the process.
    fn stuck(size: usize) {
        if !ARMED.load(Ordering::Relaxed) || EXEMPT.with(Cell::get) || OVER_LIMIT.load(Ordering::SeqCst) != 0 {
            return;
        }
        LIVE.fetch_sub(size, Ordering::Relaxed);
        Self::trace(size);
        OVER_LIMIT.store(size.max(1), Ordering::SeqCst);
        loop {
            std::thread::sleep(Duration::from_secs(1));
        }
    }

    fn served(ptr: *mut u8, size: usize) -> *mut u8 {
        if ptr.is_null() {
            Self::stuck(size);
            LIVE.fetch_sub(size, Ordering::Relaxed);
        }
        ptr
    }
}

// SAFETY: every method forwards to `System` with the caller's layout and pointer.
// The workspace denies unsafe code; a counting allocator cannot be written without it.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::on_alloc(layout.size());
        Self::served(System.alloc(layout), layout.size())
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::on_alloc(layout.size());
        Self::served(System.alloc_zeroed(layout), layout.size())
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        System.dealloc(ptr, layout)
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let grow = new_size.saturating_sub(layout.size());
        if grow > 0 {
            Self::on_alloc(grow);
            if new_size > LARGEST.load(Ordering::Relaxed) {
                let previous = LARGEST.fetch_max(new_size, Ordering::Relaxed);
                // A growing buffer is as much a site as a fresh one.
                if ARMED.load(Ordering::Relaxed) && new_size >= TRACE_THRESHOLD && new_size > previous {
                    Self::trace(new_size);
                }
            }
        }
        let new = Self::served(System.realloc(ptr, layout, new_size), grow);
        if !new.is_null() && new_size < layout.size() {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        new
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
    Usage { peak: PEAK.load(Ordering::Relaxed).saturating_sub(base), largest: LARGEST.load(Ordering::Relaxed) }
}

/// The size of the request that hit the hard limit (or failed), if one did.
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
