//! Large read-only tables, backed by 2 MiB pages where Linux offers them.
//!
//! A step reads the routes of scattered spikes. With 4 KiB pages nearly
//! every spike of a large network lands on a page the TLB does not hold,
//! and in a virtual machine each such miss walks two page tables. On
//! random:100000, backing the route table with transparent huge pages
//! saves about a fifth of the time of a step. Tables below 2 MiB, and
//! other systems, use an ordinary heap allocation. The contents are the
//! same either way; only where they live changes.

use std::ops::Deref;

/// Size of a huge page, and the least table worth one.
const HUGE_PAGE: usize = 2 << 20;

/// An immutable slice of `T`, in its own mapping when it is large.
pub struct Table<T: Copy> {
    store: Store<T>,
}

enum Store<T> {
    Heap(Box<[T]>),
    #[cfg(target_os = "linux")]
    Mapped(mapped::Mapping<T>),
}

impl<T: Copy> Table<T> {
    /// A table holding a copy of `data`.
    pub fn new(data: &[T]) -> Self {
        Table::mapped(data).unwrap_or_else(|| Table { store: Store::Heap(data.into()) })
    }

    /// `data` copied into a mapping of its own, if it is large enough and
    /// the system gives one.
    fn mapped(data: &[T]) -> Option<Self> {
        #[cfg(target_os = "linux")]
        if std::mem::size_of_val(data) >= HUGE_PAGE {
            return mapped::Mapping::new(data).map(|m| Table { store: Store::Mapped(m) });
        }
        let _ = data;
        None
    }

    /// Bytes the contents take.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(&**self)
    }
}

impl<T: Copy> Deref for Table<T> {
    type Target = [T];

    #[inline(always)]
    fn deref(&self) -> &[T] {
        match &self.store {
            Store::Heap(b) => b,
            #[cfg(target_os = "linux")]
            Store::Mapped(m) => m.as_slice(),
        }
    }
}

impl<T: Copy> From<Vec<T>> for Table<T> {
    /// Keeps a small vector's allocation; copies a large one into its mapping.
    fn from(v: Vec<T>) -> Self {
        Table::mapped(&v).unwrap_or_else(|| Table { store: Store::Heap(v.into_boxed_slice()) })
    }
}

impl<T: Copy> Clone for Table<T> {
    fn clone(&self) -> Self {
        Table::new(self)
    }
}

impl<T: Copy + std::fmt::Debug> std::fmt::Debug for Table<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Table(len {})", self.len())
    }
}

#[cfg(target_os = "linux")]
mod mapped {
    use super::HUGE_PAGE;
    use std::ptr::NonNull;

    /// An anonymous mapping holding a copy of a slice, its first element
    /// on a huge-page boundary and the kernel asked for huge pages before
    /// any page of it is touched (so the first touch gets them).
    pub struct Mapping<T> {
        base: NonNull<libc::c_void>,
        mapped: usize,
        data: NonNull<T>,
        len: usize,
    }

    // SAFETY: the mapping is owned by this value alone and never written
    // after construction; sharing or moving it is like sharing a Box<[T]>.
    unsafe impl<T: Send> Send for Mapping<T> {}
    // SAFETY: as above; only shared reads happen after construction.
    unsafe impl<T: Sync> Sync for Mapping<T> {}

    impl<T: Copy> Mapping<T> {
        /// `None` if the system refuses the mapping (the caller then
        /// falls back to the heap).
        pub fn new(src: &[T]) -> Option<Self> {
            let bytes = std::mem::size_of_val(src);
            let span = bytes.next_multiple_of(HUGE_PAGE);
            let mapped = span.checked_add(HUGE_PAGE)?;
            // SAFETY: a fresh private anonymous mapping; no existing memory
            // is touched, and failure is checked.
            let base = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    mapped,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                    -1,
                    0,
                )
            };
            if base == libc::MAP_FAILED {
                return None;
            }
            let base = NonNull::new(base)?;
            let offset = (base.as_ptr() as usize).next_multiple_of(HUGE_PAGE) - base.as_ptr() as usize;
            // SAFETY: offset + span ≤ mapped, so the range is inside the
            // mapping; a huge-page boundary is aligned for any T.
            let data = unsafe { base.as_ptr().cast::<u8>().add(offset).cast::<T>() };
            // SAFETY: a hint on our own mapping; failure (no THP) leaves
            // ordinary pages, which is correct, only slower.
            unsafe { libc::madvise(data.cast(), span, libc::MADV_HUGEPAGE) };
            // SAFETY: `data` has room for src.len() elements, is aligned,
            // and does not overlap `src`.
            unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), data, src.len()) };
            Some(Mapping { base, mapped, data: NonNull::new(data)?, len: src.len() })
        }

        /// The contents.
        #[inline(always)]
        pub fn as_slice(&self) -> &[T] {
            // SAFETY: `data` holds `len` initialised elements for as long
            // as the mapping lives, and nothing writes them.
            unsafe { std::slice::from_raw_parts(self.data.as_ptr(), self.len) }
        }
    }

    impl<T> Drop for Mapping<T> {
        fn drop(&mut self) {
            // SAFETY: unmaps exactly what `new` mapped, once.
            unsafe { libc::munmap(self.base.as_ptr(), self.mapped) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_and_large_tables_hold_their_contents() {
        for n in [0usize, 1, 1000, HUGE_PAGE / 4 + 3, HUGE_PAGE] {
            let v: Vec<u32> = (0..n as u32).map(|i| i.wrapping_mul(2654435761)).collect();
            let t = Table::new(&v);
            assert_eq!(&t[..], &v[..]);
            assert_eq!(&t.clone()[..], &v[..]);
            assert_eq!(&Table::from(v.clone())[..], &v[..]);
            assert_eq!(t.bytes(), 4 * n);
        }
    }
}
