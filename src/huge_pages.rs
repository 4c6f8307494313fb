//! A global allocator that asks Linux for transparent huge pages on large
//! blocks: the system allocator's blocks, and then `madvise(MADV_HUGEPAGE)`
//! on those of [`THRESHOLD`] bytes or more. A large problem's arrays (the
//! measurement file's text, the per-configuration weights, DETMAX's
//! candidate blocks, `fk`'s output) are then first touched in 2 MiB
//! pages instead of 4 KiB ones: `plan --method m3` takes 2,733 page
//! faults instead of 26,753 on the project's VM, each one a trap into the
//! kernel (BENCHMARKS.md, "Start-up and page faults"). The values
//! computed do not change.
//!
//! The `hexcal` binary installs it; a program using the library can do the
//! same:
//!
//! ```no_run
//! #[global_allocator]
//! static ALLOC: hexcal::huge_pages::HugePages = hexcal::huge_pages::HugePages;
//! ```
//!
//! Elsewhere than on Linux it is the system allocator and nothing more.
//! Where the kernel has huge pages disabled, the advice has no effect.

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks of at least this many bytes are advised onto huge pages: two of
/// them, so that every such block holds at least one whole aligned page.
pub const THRESHOLD: usize = 4 << 20;

/// The system allocator, with huge pages advised on large blocks.
#[derive(Clone, Copy, Debug, Default)]
pub struct HugePages;

// SAFETY: every call is forwarded to `System` with the same arguments;
// the advice only changes how the kernel backs the block's pages.
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract for `alloc` is `System`'s.
        let p = unsafe { System.alloc(layout) };
        advise(p, layout.size());
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        advise(p, layout.size());
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `ptr` came from `System` with this layout.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        advise(p, new_size);
        p
    }
}

/// Advise the pages of the block `[p, p + size)` onto huge pages when it
/// is large. Only the size test is inlined at the allocation sites: the
/// call is out of line, so that the program's code does not grow.
#[inline(always)]
fn advise(p: *mut u8, size: usize) {
    if size >= THRESHOLD && !p.is_null() {
        advise_large(p, size);
    }
}

/// [`advise`] for a large block. The advice is a hint: its result is not
/// checked, because the block is usable either way.
#[cold]
#[inline(never)]
fn advise_large(p: *mut u8, size: usize) {
    #[cfg(not(target_os = "linux"))]
    let _ = (p, size);
    #[cfg(target_os = "linux")]
    {
        let page = page_size();
        let start = p as usize & !(page - 1);
        let end = (p as usize).saturating_add(size).next_multiple_of(page);
        // SAFETY: the range covers pages of a block the allocator owns
        // (and, at its ends, of the same mapping); MADV_HUGEPAGE changes
        // no contents.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

/// The kernel's page size, asked once.
#[cfg(target_os = "linux")]
fn page_size() -> usize {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static PAGE: AtomicUsize = AtomicUsize::new(0);
    match PAGE.load(Ordering::Relaxed) {
        0 => {
            // SAFETY: sysconf has no preconditions.
            let asked = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
            let page = usize::try_from(asked)
                .ok()
                .filter(|p| p.is_power_of_two())
                .unwrap_or(4096);
            PAGE.store(page, Ordering::Relaxed);
            page
        }
        page => page,
    }
}
