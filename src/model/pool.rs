//! A real-time worker pool: the step's phases on every core.
//!
//! **Contract.** [`Pool::new`] starts `threads − 1` helper threads and
//! allocates everything the pool will ever use. After that, running a
//! phase ([`Pool::run`]) allocates nothing and takes no lock: the caller
//! publishes the phase in one atomic word (its generation and the next
//! share to take); helpers spin on it for [`SPIN`] and only then park, so
//! that phases in quick succession (the step's) wake them without a
//! system call, and a pool idle between ticks costs no core. Every thread,
//! the caller too, takes shares from that word until none is left; the
//! caller returns when every share is finished. A helper that is late
//! (off its CPU on a busy machine) holds nothing up: the caller takes its
//! share. Dropping the pool stops and joins the helpers.
//!
//! A phase is a `Fn(share, shares)` with [`SHARES_PER_THREAD`] shares
//! per thread ([`Pool::shares`]): it must split its work by share index
//! into disjoint parts ([`share`]; [`Parts`]
//! hands out disjoint pieces of a slice). Which thread runs a share is
//! not fixed, so what a share computes must depend on its index only.
//! With one thread there are no helpers and a phase is a plain call.

use std::cell::UnsafeCell;
use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a helper spins for the next phase before it parks.
pub const SPIN: Duration = Duration::from_micros(200);

/// Shares of a phase per thread, with more than one thread. With one
/// share per thread a helper that starts late (woken from its park, or
/// off its CPU for a moment) leaves the caller to run the helper's whole
/// half after its own; with four, the caller takes the shares the late
/// helper has not, and the phase ends within about a share of the work's
/// even split.
pub const SHARES_PER_THREAD: usize = 4;

/// Bits of [`Shared::word`] that count shares taken.
const SHARE_BITS: u32 = 16;
const SHARE_MASK: u64 = (1 << SHARE_BITS) - 1;

/// The phase being run, as the helpers see it.
type Job = &'static (dyn Fn(usize, usize) + Sync);

/// A pool of `threads − 1` helpers and the caller.
pub struct Pool {
    threads: usize,
    /// Shares of a phase ([`Pool::shares`]).
    shares: usize,
    /// `None` with one thread: nothing to share.
    shared: Option<Arc<Shared>>,
    helpers: Vec<JoinHandle<()>>,
    /// Set while a phase runs: a second caller (a clone of the workspace
    /// on another thread) runs its phase alone instead of waiting.
    busy: AtomicBool,
}

struct Shared {
    /// The phase's generation (high bits) and its next share to take
    /// (the low [`SHARE_BITS`]).
    word: AtomicU64,
    /// Shares of the current phase finished.
    done: AtomicUsize,
    /// Set to stop: helpers return.
    stop: AtomicBool,
    /// A helper's share of a phase panicked.
    panicked: AtomicBool,
    /// Shares of a phase: [`SHARES_PER_THREAD`] for each thread (the
    /// helpers started, and the caller).
    shares: AtomicUsize,
    /// Per helper: it is parked, or about to (then the caller unparks it).
    parked: Vec<AtomicBool>,
    job: UnsafeCell<Option<Job>>,
}

// SAFETY: `job` is written only by the caller of `Pool::run` (which holds
// `busy`), before the Release store of `word` that publishes its phase
// and after every share of the previous phase is finished (Acquire on
// `done`); a helper reads it only after taking a share of that phase
// (an AcqRel compare-exchange on `word`), and the phase cannot finish
// before that share does. So reads and writes never overlap.
unsafe impl Sync for Shared {}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool")
            .field("threads", &self.threads)
            .finish()
    }
}

impl Default for Pool {
    /// One thread: no helpers.
    fn default() -> Self {
        Self::new(1)
    }
}

impl Pool {
    /// A pool of `threads` (at least 1): the caller and `threads − 1`
    /// helpers, started now. Threads that cannot be started are left out
    /// (see [`Pool::threads`]).
    pub fn new(threads: usize) -> Self {
        let want = threads.clamp(1, SHARE_MASK as usize);
        let mut pool = Pool {
            threads: 1,
            shares: 1,
            shared: None,
            helpers: Vec::new(),
            busy: AtomicBool::new(false),
        };
        if want == 1 {
            return pool;
        }
        let shared = Arc::new(Shared {
            word: AtomicU64::new(SHARE_MASK),
            done: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            shares: AtomicUsize::new(1),
            parked: (1..want).map(|_| AtomicBool::new(false)).collect(),
            job: UnsafeCell::new(None),
        });
        for i in 1..want {
            let s = shared.clone();
            match std::thread::Builder::new()
                .name(format!("grm-worker-{i}"))
                .spawn(move || helper(&s, i))
            {
                Ok(h) => pool.helpers.push(h),
                Err(_) => break,
            }
        }
        // Published to the helpers by the first phase's word.
        pool.threads = pool.helpers.len() + 1;
        pool.shares = pool.threads * SHARES_PER_THREAD;
        shared.shares.store(pool.shares, Ordering::Relaxed);
        pool.shared = Some(shared);
        pool
    }

    /// Threads that work a phase, the caller's included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Shares of each phase: [`SHARES_PER_THREAD`] per thread, or one
    /// with one thread.
    pub fn shares(&self) -> usize {
        self.shares
    }

    /// Pins helper `i` (1-based, as its worker index) to `cpus[i]` where
    /// there is one and, with a `priority`, asks for SCHED_FIFO at it for
    /// each; says in one line what was granted. `cpus[0]` is the
    /// caller's, which pins itself.
    pub fn schedule(&self, cpus: &[usize], priority: Option<i32>) -> String {
        use std::os::unix::thread::JoinHandleExt;
        let (mut pinned, mut fifo) = (0, 0);
        for (k, h) in self.helpers.iter().enumerate() {
            let t = h.as_pthread_t();
            if let Some(&cpu) = cpus.get(k + 1) {
                // SAFETY: a zeroed cpu_set_t is valid; CPU_SET stays in its
                // bounds for cpu < CPU_SETSIZE; `t` is a live thread (joined
                // only on drop).
                let ok = cpu < libc::CPU_SETSIZE as usize
                    && unsafe {
                        let mut set: libc::cpu_set_t = std::mem::zeroed();
                        libc::CPU_SET(cpu, &mut set);
                        libc::pthread_setaffinity_np(
                            t,
                            std::mem::size_of::<libc::cpu_set_t>(),
                            &set,
                        ) == 0
                    };
                pinned += ok as usize;
            }
            if let Some(p) = priority {
                let param = libc::sched_param { sched_priority: p };
                // SAFETY: `param` is a valid sched_param; `t` is a live thread.
                let ok = unsafe { libc::pthread_setschedparam(t, libc::SCHED_FIFO, &param) } == 0;
                fifo += ok as usize;
            }
        }
        let n = self.helpers.len();
        match priority {
            Some(p) => {
                format!("{n} helpers: {pinned} pinned to CPUs of their own, {fifo} SCHED_FIFO {p}")
            }
            None => format!("{n} helpers: {pinned} pinned to CPUs of their own"),
        }
    }

    /// Runs `phase(share, shares)` for every share `0..shares`, on the
    /// pool's threads (the caller's included), and returns when all are
    /// done. Allocates nothing; wakes parked helpers (a system call) only
    /// after they have been idle for [`SPIN`]. When another thread is
    /// running a phase on this pool, runs `phase(0, 1)` alone.
    ///
    /// # Panics
    ///
    /// When a share panicked (after every share taken is done).
    pub fn run<F: Fn(usize, usize) + Sync>(&self, phase: &F) {
        let Some(shared) = &self.shared else {
            return phase(0, 1);
        };
        if self.busy.swap(true, Ordering::Acquire) {
            return phase(0, 1);
        }
        let n = self.shares;
        let job: &(dyn Fn(usize, usize) + Sync) = phase;
        // SAFETY: the reference is only used by helpers holding a share of
        // this phase: `Wait` below (also on unwinding) returns only when
        // every share is finished or was never taken, and the slot is
        // overwritten before the next phase.
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize, usize) + Sync), Job>(job) };
        // SAFETY: no helper reads `job` now (see `Shared`'s Sync).
        unsafe { *shared.job.get() = Some(job) };
        shared.done.store(0, Ordering::Relaxed);
        let generation = (shared.word.load(Ordering::Relaxed) >> SHARE_BITS) + 1;
        shared
            .word
            .store(generation << SHARE_BITS, Ordering::SeqCst);
        for (p, h) in shared.parked.iter().zip(&self.helpers) {
            if p.load(Ordering::SeqCst) {
                h.thread().unpark();
            }
        }
        struct Wait<'a>(&'a Shared, usize, &'a AtomicBool);
        impl Drop for Wait<'_> {
            fn drop(&mut self) {
                // Shares nobody took (after one of the caller's panicked) are
                // closed, then those taken are waited for: spinning,
                // yielding the core only when a helper is late in its
                // share (more threads than cores).
                let left = close(self.0, self.1);
                self.0.done.fetch_add(left, Ordering::Relaxed);
                let mut spins = 0u32;
                while self.0.done.load(Ordering::Acquire) < self.1 {
                    spins = spins.wrapping_add(1);
                    if spins.is_multiple_of(4096) {
                        std::thread::yield_now();
                    } else {
                        std::hint::spin_loop();
                    }
                }
                self.2.store(false, Ordering::Release);
            }
        }
        let wait = Wait(shared, n, &self.busy);
        // A share of the caller's that panics is counted done like any
        // other (else the wait below would wait for it forever), and its
        // panic goes on once every share is finished.
        let mut own_panic = None;
        while let Some(s) = take(shared, n) {
            let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| phase(s, n)));
            shared.done.fetch_add(1, Ordering::Release);
            if let Err(p) = ran {
                own_panic = Some(p);
                break;
            }
        }
        drop(wait);
        let helper_panicked = shared.panicked.swap(false, Ordering::Relaxed);
        if let Some(p) = own_panic {
            std::panic::resume_unwind(p);
        }
        if helper_panicked {
            panic!("a share of a pool phase panicked");
        }
    }
}

/// Takes the next share of the current phase, if one is left.
fn take(shared: &Shared, n: usize) -> Option<usize> {
    let mut w = shared.word.load(Ordering::Acquire);
    loop {
        let s = (w & SHARE_MASK) as usize;
        if s >= n {
            return None;
        }
        match shared
            .word
            .compare_exchange_weak(w, w + 1, Ordering::AcqRel, Ordering::Acquire)
        {
            Ok(_) => return Some(s),
            Err(now) => w = now,
        }
    }
}

/// Takes every share left of the current phase without running it;
/// returns how many.
fn close(shared: &Shared, n: usize) -> usize {
    let w = shared.word.fetch_or(SHARE_MASK, Ordering::AcqRel);
    n.saturating_sub((w & SHARE_MASK) as usize)
}

/// A helper's life: wait for a phase with shares left, take and run them,
/// count each done.
fn helper(shared: &Shared, worker: usize) {
    let parked = &shared.parked[worker - 1];
    let n = || shared.shares.load(Ordering::Relaxed);
    let left = || ((shared.word.load(Ordering::SeqCst) & SHARE_MASK) as usize) < n();
    loop {
        let t0 = Instant::now();
        let mut spins = 0u32;
        while !left() && !shared.stop.load(Ordering::Acquire) {
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(64) || t0.elapsed() < SPIN {
                std::hint::spin_loop();
                continue;
            }
            // Park unless a phase came meanwhile: the caller stores the
            // word, then looks at `parked` (both SeqCst), so one of the
            // two sees the other.
            parked.store(true, Ordering::SeqCst);
            if !left() && !shared.stop.load(Ordering::SeqCst) {
                std::thread::park();
            }
            parked.store(false, Ordering::SeqCst);
        }
        if shared.stop.load(Ordering::Acquire) {
            return;
        }
        let n = n();
        while let Some(s) = take(shared, n) {
            // SAFETY: this helper holds share `s` of the phase whose job
            // the slot holds (see `Shared`'s Sync).
            if let Some(job) = unsafe { *shared.job.get() } {
                let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(s, n)));
                if ran.is_err() {
                    shared.panicked.store(true, Ordering::Relaxed);
                }
            }
            shared.done.fetch_add(1, Ordering::Release);
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        let Some(shared) = &self.shared else {
            return;
        };
        shared.stop.store(true, Ordering::SeqCst);
        for h in self.helpers.drain(..) {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

/// The CPUs this process may run on (its affinity set), in order; the
/// CPUs of the machine when the set cannot be read.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is valid; sched_getaffinity writes at
    // most its size into it, for this thread; CPU_ISSET reads in bounds
    // for cpu < CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0 {
            let cpus: Vec<usize> = (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect();
            if !cpus.is_empty() {
                return cpus;
            }
        }
    }
    (0..std::thread::available_parallelism().map_or(1, |n| n.get())).collect()
}

/// The part `[start, end)` of `0..total` that worker `w` of `n` takes:
/// contiguous, in worker order, as even as whole units allow.
pub fn share(total: usize, w: usize, n: usize) -> std::ops::Range<usize> {
    (total * w / n)..(total * (w + 1) / n)
}

/// A slice that the workers of one phase write in disjoint parts.
pub(crate) struct Parts<'a, T> {
    ptr: *mut T,
    len: usize,
    _slice: PhantomData<&'a mut [T]>,
}

// SAFETY: a `Parts` only hands out `&mut` pieces under `part`'s contract
// (no two overlap), so sharing it between threads is sharing disjoint
// `&mut [T]`, which is sound for `T: Send`.
unsafe impl<T: Send> Sync for Parts<'_, T> {}

impl<'a, T> Parts<'a, T> {
    pub(crate) fn new(slice: &'a mut [T]) -> Self {
        Self {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _slice: PhantomData,
        }
    }

    /// The piece `range` of the slice.
    ///
    /// # Safety
    ///
    /// No two pieces in use at the same time overlap.
    ///
    /// # Panics
    ///
    /// When `range` is not inside the slice.
    #[allow(clippy::mut_from_ref)] // the point: disjoint pieces from a shared handle
    pub(crate) unsafe fn part(&self, range: std::ops::Range<usize>) -> &'a mut [T] {
        assert!(range.start <= range.end && range.end <= self.len);
        // SAFETY: in bounds (checked); not overlapping any other piece in
        // use (the caller's promise), and the slice is borrowed for 'a.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.len()) }
    }
}

/// A slice that the workers of one phase write at scattered indices,
/// no index by two of them.
pub(crate) struct Scattered<'a, T> {
    ptr: *mut T,
    len: usize,
    _slice: PhantomData<&'a mut [T]>,
}

// SAFETY: a `Scattered` is only written under `write`'s contract (no
// index by two threads in one phase), so sharing it is sharing disjoint
// elements, which is sound for `T: Send`.
unsafe impl<T: Send> Sync for Scattered<'_, T> {}

impl<'a, T: Copy> Scattered<'a, T> {
    pub(crate) fn new(slice: &'a mut [T]) -> Self {
        Self {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _slice: PhantomData,
        }
    }

    /// Writes `x` at index `i`.
    ///
    /// # Safety
    ///
    /// No other thread reads or writes index `i` while the slice is
    /// shared.
    ///
    /// # Panics
    ///
    /// When `i` is not inside the slice.
    pub(crate) unsafe fn write(&self, i: usize, x: T) {
        assert!(i < self.len);
        // SAFETY: in bounds (checked); nobody else touches index `i` (the
        // caller's promise), and the slice is borrowed for 'a.
        unsafe { *self.ptr.add(i) = x }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_thread_has_no_helpers_and_runs_the_phase_on_the_caller() {
        let pool = Pool::new(1);
        assert_eq!(pool.threads(), 1);
        assert!(pool.helpers.is_empty());
        let me = std::thread::current().id();
        let ran = AtomicUsize::new(0);
        pool.run(&|w, n| {
            assert_eq!((w, n), (0, 1));
            assert_eq!(std::thread::current().id(), me);
            ran.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(ran.load(Ordering::Relaxed), 1);
    }

    /// Many phases in a row, some after the helpers have parked: every
    /// worker runs every phase exactly once (no lost wake-up: the test
    /// would hang), and each phase sees the previous one's writes
    /// complete (no torn result).
    #[test]
    fn many_rapid_phases_lose_no_wake_up_and_tear_no_result() {
        let pool = Pool::new(3);
        assert_eq!(pool.threads(), 3);
        let len = 1000;
        let mut data = vec![0u64; len];
        let runs = AtomicUsize::new(0);
        for round in 0..5000u64 {
            if round % 1000 == 999 {
                // Long enough for the helpers to park.
                std::thread::sleep(SPIN * 3);
            }
            let parts = Parts::new(&mut data);
            pool.run(&|w, n| {
                runs.fetch_add(1, Ordering::Relaxed);
                // SAFETY: `share` gives workers disjoint ranges.
                let mine = unsafe { parts.part(share(len, w, n)) };
                for x in mine {
                    assert_eq!(*x, round, "a write of the last phase is missing");
                    *x += 1;
                }
            });
        }
        assert_eq!(runs.load(Ordering::Relaxed), pool.shares() * 5000);
        assert_eq!(pool.shares(), 3 * SHARES_PER_THREAD);
        assert!(data.iter().all(|&x| x == 5000));
    }

    /// Runs `phase` on a pool of two `times` times, each run reaching the
    /// caller as a panic; then a phase that runs every share.
    fn panics_reach_the_caller_and_the_pool_goes_on(
        times: usize,
        phase: &(dyn Fn(usize, usize) + Sync),
    ) {
        let pool = Pool::new(2);
        for _ in 0..times {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool.run(&phase)));
            assert!(r.is_err());
        }
        let ran = AtomicUsize::new(0);
        pool.run(&|_, _| {
            ran.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(ran.load(Ordering::Relaxed), 2 * SHARES_PER_THREAD);
    }

    #[test]
    fn a_panicking_share_reaches_the_caller_and_the_pool_goes_on() {
        panics_reach_the_caller_and_the_pool_goes_on(1, &|w, _| assert_ne!(w, 1, "worker 1 fails"));
    }

    #[test]
    fn a_share_of_the_callers_that_panics_is_counted_and_its_panic_goes_on() {
        // Every share panics, so the caller's own does too.
        panics_reach_the_caller_and_the_pool_goes_on(200, &|_, _| panic!("every share fails"));
    }

    #[test]
    fn shares_cover_the_range_in_order() {
        for n in 1..6 {
            let mut next = 0;
            for w in 0..n {
                let r = share(17, w, n);
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, 17);
        }
    }
}
