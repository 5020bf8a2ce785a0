//! Per-thread reusable `f64` buffers for the eigensolver's per-block temporaries.
//!
//! A block temporary of a 10K-vertex mesh is about 1.3 MB, above glibc's mmap threshold, so
//! allocating it per Lanczos step cost page faults and zeroing: about 7% of a solve (perf).

use std::cell::RefCell;

thread_local! {
    static POOL: RefCell<Vec<Vec<f64>>> = const { RefCell::new(Vec::new()) };
}

/// A buffer of `len` values taken from this thread's pool (its contents are arbitrary finite
/// values left by an earlier user, or zeros when it grew); hand it back with [`put`].
pub(crate) fn take(len: usize) -> Vec<f64> {
    let mut v = POOL.with(|p| p.borrow_mut().pop()).unwrap_or_default();
    if v.len() >= len {
        v.truncate(len);
    } else {
        v.resize(len, 0.0);
    }
    v
}

/// Returns a buffer from [`take`] to this thread's pool (at most four are kept).
pub(crate) fn put(v: Vec<f64>) {
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        if p.len() < 4 {
            p.push(v);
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
    }
}
