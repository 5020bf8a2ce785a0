//! Per-thread reusable `f64` buffers for the eigensolver's per-block temporaries.
//!
//! A block temporary of a 10K-vertex mesh is about 1.3 MB and its Krylov basis (and the basis's
//! transpose) 64 MB each, above glibc's mmap threshold, so allocating them per Lanczos step or per
//! mesh cost page faults and zeroing: about 7% of a solve and of the track's feature-point stage
//! (perf). Each worker thread keeps its buffers for its next mesh.

use std::cell::RefCell;

thread_local! {
    static POOL: RefCell<Vec<Vec<f64>>> = const { RefCell::new(Vec::new()) };
    static POOL_F32: RefCell<Option<Vec<f32>>> = const { RefCell::new(None) };
}

/// An `f32` buffer of `len` values (arbitrary contents) from this thread's one-buffer `f32`
/// pool (the basis's rounded copy); hand it back with [`put_f32`].
pub(crate) fn take_f32(len: usize) -> Vec<f32> {
    sized(
        POOL_F32.with(|p| p.borrow_mut().take()).unwrap_or_default(),
        len,
        0.0,
    )
}

/// Returns a buffer from [`take_f32`] (the larger of it and the kept one is kept).
pub(crate) fn put_f32(v: Vec<f32>) {
    POOL_F32.with(|p| {
        let mut p = p.borrow_mut();
        if p.as_ref().is_none_or(|old| old.capacity() < v.capacity()) {
            *p = Some(v);
        }
    });
}

/// A buffer of `len` values taken from this thread's pool (its contents are arbitrary finite
/// values left by an earlier user, or zeros when it grew); hand it back with [`put`].
pub(crate) fn take(len: usize) -> Vec<f64> {
    // The smallest kept buffer that is large enough, else the largest (grown).
    let v = POOL
        .with(|p| {
            let mut p = p.borrow_mut();
            let fit = (0..p.len())
                .filter(|&i| p[i].capacity() >= len)
                .min_by_key(|&i| p[i].capacity())
                .or_else(|| (0..p.len()).max_by_key(|&i| p[i].capacity()));
            fit.map(|i| p.swap_remove(i))
        })
        .unwrap_or_default();
    sized(v, len, 0.0)
}

/// `v` at length `len`: truncated, or grown within its capacity, or else replaced by a fresh
/// zeroed allocation (calloc: large ones come as untouched zero pages, faulted in as they are
/// first written) instead of growing and filling the old one.
fn sized<T: Copy>(mut v: Vec<T>, len: usize, zero: T) -> Vec<T> {
    if v.len() >= len {
        v.truncate(len);
    } else if v.capacity() >= len {
        v.resize(len, zero);
    } else {
        v = vec![zero; len];
    }
    v
}

/// Returns a buffer from [`take`] to this thread's pool (the four largest are kept).
pub(crate) fn put(v: Vec<f64>) {
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        p.push(v);
        if p.len() > 4 {
            let smallest = (0..p.len()).min_by_key(|&i| p[i].capacity()).unwrap();
            p.swap_remove(smallest);
        }
    });
}

#[cfg(test)]
mod tests {
    #[test]
    fn buffers_have_the_asked_length_and_are_reused() {
        let a = super::take(10);
        assert_eq!(a.len(), 10);
        let ptr = a.as_ptr();
        super::put(a);
        let b = super::take(5);
        assert_eq!(b.len(), 5);
        assert_eq!(b.as_ptr(), ptr);
        super::put(b);
        let c = super::take(20);
        assert_eq!(c.len(), 20);
        // A large buffer is found again among smaller ones.
        let big = super::take(1000);
        let big_ptr = big.as_ptr();
        super::put(c);
        super::put(big);
        super::put(super::take(3));
        let again = super::take(900);
        assert_eq!(again.as_ptr(), big_ptr);
    }
}
