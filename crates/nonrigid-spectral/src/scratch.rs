//! Reusable `f64` and `f32` buffers for the eigensolver's per-block temporaries and its basis.
//!
//! A block temporary of a 10K-vertex mesh is about 1.3 MB and its Krylov basis (and the basis's
//! `f32` copy) tens of MB, above glibc's mmap threshold, so allocating them per Lanczos step or
//! per mesh cost page faults and zeroing: about 7% of a solve and of the track's feature-point
//! stage (perf). Buffers below [`SHARED_FROM`] values stay with the thread that used them (the
//! block temporaries of the row- and column-parallel loops); larger ones (a basis, its copy, the
//! Ritz vectors) go to one pool that every thread draws from, so the next solve reuses them
//! whichever pool thread runs it (a solve started outside the rayon pool runs on any of its
//! threads).

use std::cell::RefCell;
use std::sync::Mutex;
use std::thread::LocalKey;

/// Buffers of at least this many values (8 MB of `f64`) are shared by all threads.
pub(crate) const SHARED_FROM: usize = 1 << 20;

/// Buffers kept by each thread's pool and by the shared one (the largest are kept).
const KEPT: usize = 4;

thread_local! {
    static POOL: RefCell<Vec<Vec<f64>>> = const { RefCell::new(Vec::new()) };
    static POOL_F32: RefCell<Vec<Vec<f32>>> = const { RefCell::new(Vec::new()) };
}

static SHARED: Mutex<Vec<Vec<f64>>> = Mutex::new(Vec::new());
static SHARED_F32: Mutex<Vec<Vec<f32>>> = Mutex::new(Vec::new());

/// A list of kept buffers.
type Pool<T> = Vec<Vec<T>>;

/// A buffer of `len` values taken from this thread's pool, or from the shared one for large
/// lengths (its contents are arbitrary finite values left by an earlier user, or zeros where it
/// grew); hand it back with [`put`].
pub(crate) fn take(len: usize) -> Vec<f64> {
    take_from(&POOL, &SHARED, len)
}

/// Returns a buffer from [`take`] (to the pool it came from, by its capacity).
pub(crate) fn put(v: Vec<f64>) {
    put_into(&POOL, &SHARED, v)
}

/// An `f32` buffer of `len` values (arbitrary contents), as [`take`]; hand it back with
/// [`put_f32`].
pub(crate) fn take_f32(len: usize) -> Vec<f32> {
    take_from(&POOL_F32, &SHARED_F32, len)
}

/// Returns a buffer from [`take_f32`].
pub(crate) fn put_f32(v: Vec<f32>) {
    put_into(&POOL_F32, &SHARED_F32, v)
}

/// [`take`] for either scalar: the shared pool from [`SHARED_FROM`] values, else the thread's.
fn take_from<T: Copy + Default>(
    local: &'static LocalKey<RefCell<Pool<T>>>,
    shared: &Mutex<Pool<T>>,
    len: usize,
) -> Vec<T> {
    let v = if len >= SHARED_FROM {
        pick(&mut shared.lock().unwrap_or_else(|e| e.into_inner()), len)
    } else {
        local.with(|p| pick(&mut p.borrow_mut(), len))
    };
    sized(v.unwrap_or_default(), len, T::default())
}

/// [`put`] for either scalar, by the buffer's capacity.
fn put_into<T>(local: &'static LocalKey<RefCell<Pool<T>>>, shared: &Mutex<Pool<T>>, v: Vec<T>) {
    if v.capacity() >= SHARED_FROM {
        keep(&mut shared.lock().unwrap_or_else(|e| e.into_inner()), v);
    } else {
        local.with(|p| keep(&mut p.borrow_mut(), v));
    }
}

/// Removes from `pool` the smallest buffer of at least `len` values, else the largest (which
/// [`sized`] then replaces).
fn pick<T>(pool: &mut Pool<T>, len: usize) -> Option<Vec<T>> {
    let fit = (0..pool.len())
        .filter(|&i| pool[i].capacity() >= len)
        .min_by_key(|&i| pool[i].capacity())
        .or_else(|| (0..pool.len()).max_by_key(|&i| pool[i].capacity()));
    fit.map(|i| pool.swap_remove(i))
}

/// Adds `v` to `pool`, dropping the smallest buffer beyond [`KEPT`].
fn keep<T>(pool: &mut Pool<T>, v: Vec<T>) {
    pool.push(v);
    if pool.len() > KEPT {
        let smallest = (0..pool.len()).min_by_key(|&i| pool[i].capacity()).unwrap();
        pool.swap_remove(smallest);
    }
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

    #[test]
    fn large_buffers_go_to_the_shared_pool_and_small_ones_stay_with_the_thread() {
        let local_holds = |ptr: usize| {
            super::POOL.with(|p| p.borrow().iter().any(|v| v.as_ptr() as usize == ptr))
        };
        let small = super::take(super::SHARED_FROM - 1);
        let small_ptr = small.as_ptr() as usize;
        super::put(small);
        assert!(local_holds(small_ptr));
        // Another thread does not get this thread's small buffer.
        let other = std::thread::spawn(|| {
            let v = super::take(super::SHARED_FROM - 1);
            let p = v.as_ptr() as usize;
            super::put(v);
            p
        })
        .join()
        .unwrap();
        assert_ne!(other, small_ptr);
        // A large one leaves this thread's pool for the shared one (where any thread may take
        // it; which one does is not asserted, as other tests draw from it concurrently).
        let big = super::take(super::SHARED_FROM);
        let big_ptr = big.as_ptr() as usize;
        super::put(big);
        assert!(!local_holds(big_ptr));
    }

    #[test]
    fn the_pools_hand_out_the_smallest_fit_and_keep_the_largest() {
        let mut pool: Vec<Vec<f64>> = [10, 40, 20]
            .iter()
            .map(|&n| Vec::with_capacity(n))
            .collect();
        assert_eq!(super::pick(&mut pool, 15).unwrap().capacity(), 20);
        // Nothing fits: the largest is handed out (to be replaced by a larger allocation).
        assert_eq!(super::pick(&mut pool, 100).unwrap().capacity(), 40);
        assert_eq!(pool.len(), 1);
        for n in [5, 50, 30, 1, 70] {
            super::keep(&mut pool, Vec::with_capacity(n));
        }
        let mut caps: Vec<usize> = pool.iter().map(|v| v.capacity()).collect();
        caps.sort();
        assert_eq!(caps, [10, 30, 50, 70]);
        assert_eq!(
            super::sized(Vec::<f64>::with_capacity(8), 6, 0.0),
            vec![0.0; 6]
        );
    }
}
