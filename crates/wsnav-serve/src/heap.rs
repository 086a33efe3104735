//! What the process's allocator holds (glibc on Linux; zeros elsewhere): the health line reports
//! it beside the resident memory, so that the memory a vehicle costs can be told apart from the
//! allocator's free space.

/// The allocator's figures (KiB).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Heap {
    /// Allocated and in use.
    pub in_use_kib: u64,
    /// Obtained from the system and free (fragmentation, and the arenas' tops).
    pub free_kib: u64,
    /// Of the in-use memory, in blocks mapped on their own (large allocations).
    pub mapped_kib: u64,
}

/// The allocator's figures now.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn heap() -> Heap {
    // SAFETY: mallinfo2 only reads the allocator's statistics (it takes each arena's lock).
    #[allow(unsafe_code)]
    let i = unsafe { libc::mallinfo2() };
    Heap {
        in_use_kib: ((i.uordblks + i.hblkhd) / 1024) as u64,
        free_kib: (i.fordblks / 1024) as u64,
        mapped_kib: (i.hblkhd / 1024) as u64,
    }
}

/// The allocator's figures now (unknown on this platform: zeros).
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn heap() -> Heap {
    Heap::default()
}

/// Gives the allocator's free memory back to the system where whole pages are free (glibc's
/// `malloc_trim`: every arena, not only its top); nothing elsewhere.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn trim() {
    // SAFETY: malloc_trim takes each arena's lock and only returns free pages.
    #[allow(unsafe_code)]
    unsafe {
        libc::malloc_trim(0);
    }
}

/// Gives the allocator's free memory back to the system (nothing on this platform).
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn trim() {}
