//! Allocation of the large per-vertex arrays the estimators write.
//!
//! On a 524k-vertex mesh the default curvature estimator writes about 60 MiB of fresh
//! arrays; with 4 KiB pages that is 15,000 page faults, 12–15 % of its single-thread time.
//! [`zeroed_vec`] allocates zeroed memory (which the system allocator takes untouched from
//! the kernel for large sizes) and, on Linux, asks the kernel to back it with transparent
//! huge pages, so that one 2 MiB fault replaces 512 small ones. The advice changes no
//! value: where huge pages are unavailable or disabled the memory behaves as before.

use std::alloc::{Layout, alloc_zeroed, handle_alloc_error};

use glam::Vec3;

/// Types for which all-zero bytes are a valid value (zero).
///
/// # Safety
/// Implement only for types whose every field is a number type (or an array or struct of
/// them) with no padding requirements beyond the fields: all-zero bytes must be a valid
/// value.
pub(crate) unsafe trait Zeroable: Sized {}

// SAFETY: all-zero bytes are 0 for these number types.
unsafe impl Zeroable for f32 {}
unsafe impl Zeroable for f64 {}
unsafe impl Zeroable for u32 {}
// SAFETY: `Vec3` is `#[repr(C)]` with three `f32` fields.
unsafe impl Zeroable for Vec3 {}
// SAFETY: an array of zeroable elements is zeroable.
unsafe impl<T: Zeroable, const N: usize> Zeroable for [T; N] {}

/// Below this size the advice cannot cover a whole huge page.
const HUGE_PAGE: usize = 2 << 20;

/// `len` zeros, backed by huge pages where the OS offers them (see the module docs).
pub(crate) fn zeroed_vec<T: Zeroable>(len: usize) -> Vec<T> {
    let layout = Layout::array::<T>(len).expect("array layout overflows isize");
    if layout.size() == 0 {
        return Vec::new();
    }
    // SAFETY: the layout has a non-zero size.
    let ptr = unsafe { alloc_zeroed(layout) }.cast::<T>();
    if ptr.is_null() {
        handle_alloc_error(layout);
    }
    if layout.size() >= 2 * HUGE_PAGE {
        advise_huge_pages(ptr.cast(), layout.size());
    }
    // SAFETY: `ptr` was allocated by the global allocator with the layout of `len` values of
    // `T` (what `Vec` deallocates with at capacity `len`), and zeroed memory holds `len`
    // valid values because `T: Zeroable`.
    unsafe { Vec::from_raw_parts(ptr, len, len) }
}

/// Asks the kernel to back the whole huge pages inside `[start, start + len)` with
/// transparent huge pages (`madvise(MADV_HUGEPAGE)`); failure only means small pages.
#[cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]
fn advise_huge_pages(start: *mut u8, len: usize) {
    /// `MADV_HUGEPAGE` on x86-64 and AArch64 Linux.
    const MADV_HUGEPAGE: i32 = 14;
    unsafe extern "C" {
        fn madvise(addr: *mut std::ffi::c_void, len: usize, advice: i32) -> i32;
    }
    let first = (start as usize).next_multiple_of(HUGE_PAGE);
    let end = (start as usize + len) / HUGE_PAGE * HUGE_PAGE;
    if end > first {
        // SAFETY: the range lies inside a live allocation of ours; the advice changes no
        // contents and its failure is harmless.
        unsafe {
            madvise(
                start.add(first - start as usize).cast(),
                end - first,
                MADV_HUGEPAGE,
            );
        }
    }
}

#[cfg(not(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
)))]
fn advise_huge_pages(_start: *mut u8, _len: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zeroed_vectors_are_zero_and_usable_at_every_size() {
        for len in [0, 1, 1000, 1 << 18] {
            let mut v: Vec<[f32; 6]> = zeroed_vec(len);
            assert_eq!(v.len(), len);
            assert!(v.iter().all(|x| *x == [0.0; 6]));
            v.push([1.0; 6]);
            assert_eq!(v[len], [1.0; 6]);
        }
        let normals: Vec<Vec3> = zeroed_vec(5);
        assert_eq!(normals, vec![Vec3::ZERO; 5]);
    }
}
