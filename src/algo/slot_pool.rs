//! The rollout's threads: steps 1–4 of a slot (encode, two GAT rounds, heads) run
//! one UAV at a time, each UAV with its own weights and inputs, so the fleet is
//! shared out over the threads: each thread claims the next unclaimed UAV until none
//! is left. Each thread owns one inference workspace (pure scratch), so a UAV's
//! numbers do not depend on which thread computed it, nor on the thread count.
//!
//! A slot is ≈ 0.25 ms of work in four phases, so the helpers are persistent and
//! spin between phases: a thread spawn per phase costs ≈ 57 µs here, and waking a
//! sleeping thread on these VMs costs about as much (a rayon pool, tried first, lost
//! the gain after every update for that reason; docs/PERFORMANCE.md). A helper parks
//! after [`SPIN_WINDOW`] without work, so it gives its core back.
//!
//! The caller never waits for a helper that has not started: a helper must take a
//! posted round before the caller withdraws it, and the caller claims whatever UAVs
//! are left. On a busy machine a late helper thus costs nothing but its spin.

use crate::nn::InferWorkspace;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle helper spins before it parks: longer than the gaps inside and
/// between slots (≤ 50 µs), far shorter than an update (≈ 0.1 s).
pub const SPIN_WINDOW: Duration = Duration::from_micros(300);

/// The rollout's `threads` threads (the caller's plus `threads − 1` persistent
/// helpers) and one [`InferWorkspace`] per thread.
pub struct SlotPool {
    helpers: Vec<Helper>,
    /// Workspace t belongs to thread t (0 is the caller's).
    workspaces: Vec<Mutex<InferWorkspace<f32>>>,
}

/// A lifetime-erased `&(dyn Fn(usize) + Sync)`: dereferenced only by a helper that
/// took its round ([`TAKEN`]), and [`SlotPool::run`] waits for such a round to end.
#[derive(Clone, Copy)]
struct Job(*const (dyn Fn(usize) + Sync + 'static));
// SAFETY: the pointee is `Sync`, and `run` keeps it alive while a helper uses it.
unsafe impl Send for Job {}

/// A mailbox's round states: no round open / posted by the caller / taken by the
/// helper (running) / withdrawn by the caller before the helper took it.
const IDLE: u8 = 0;
const POSTED: u8 = 1;
const TAKEN: u8 = 2;
const WITHDRAWN: u8 = 3;

struct Mailbox {
    job: Mutex<Option<Job>>,
    state: AtomicU8,
    panicked: AtomicBool,
    stop: AtomicBool,
}

struct Helper {
    mail: Arc<Mailbox>,
    handle: Option<JoinHandle<()>>,
}

impl SlotPool {
    /// `threads` threads in all (`threads <= 1`: everything on the caller's thread).
    pub fn new(threads: usize, workspace: impl Fn() -> InferWorkspace<f32>) -> Self {
        let threads = threads.max(1);
        let helpers = (1..threads)
            .map(|t| {
                let mail = Arc::new(Mailbox {
                    job: Mutex::new(None),
                    state: AtomicU8::new(IDLE),
                    panicked: AtomicBool::new(false),
                    stop: AtomicBool::new(false),
                });
                let m = Arc::clone(&mail);
                let handle = std::thread::Builder::new()
                    .name(format!("uavmec-slot-{t}"))
                    .spawn(move || helper_loop(&m, t))
                    .expect("the OS can start a rollout thread");
                Helper {
                    mail,
                    handle: Some(handle),
                }
            })
            .collect();
        SlotPool {
            helpers,
            workspaces: (0..threads).map(|_| Mutex::new(workspace())).collect(),
        }
    }

    /// Threads the fleet is shared over.
    pub fn threads(&self) -> usize {
        self.workspaces.len()
    }

    /// `f(m, ws, row_m)` for every UAV m, where `row_m` is `out[m*width..(m+1)*width]`.
    pub fn rows<F>(&self, out: &mut [f32], width: usize, f: F)
    where
        F: Fn(usize, &mut InferWorkspace<f32>, &mut [f32]) + Sync,
    {
        assert!(
            width > 0 && out.len().is_multiple_of(width),
            "out is [M, width]"
        );
        let n = out.len() / width;
        let rows = Disjoint::new(out);
        self.claim_each(n, &|m, ws| {
            // SAFETY: UAV m is claimed once, so row m is touched by one thread.
            f(m, ws, unsafe { rows.range(m * width, width) })
        });
    }

    /// `f(m, ws, &mut items[m])` for every UAV m.
    pub fn items<T: Send, F>(&self, items: &mut [T], f: F)
    where
        F: Fn(usize, &mut InferWorkspace<f32>, &mut T) + Sync,
    {
        let n = items.len();
        let items = Disjoint::new(items);
        self.claim_each(n, &|m, ws| {
            // SAFETY: as in `rows`.
            f(m, ws, unsafe { &mut items.range(m, 1)[0] })
        });
    }

    /// `f(m, ws_t)` for every m < n, each m claimed by one thread t.
    fn claim_each(&self, n: usize, f: &(dyn Fn(usize, &mut InferWorkspace<f32>) + Sync)) {
        let next = AtomicUsize::new(0);
        self.run(&|t| {
            let mut ws = self.workspace(t);
            loop {
                let m = next.fetch_add(1, Ordering::Relaxed);
                if m >= n {
                    break;
                }
                f(m, &mut ws);
            }
        });
    }

    /// `job(t)` on the caller (t = 0) and on every helper t that takes the round
    /// before the caller has finished its own call; returns when every taken round
    /// is done. So `job` must share out its work itself (claims), not by `t`. A
    /// panic in any of them is re-raised here. Not re-entrant.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        if self.helpers.is_empty() {
            return job(0);
        }
        // SAFETY: only the lifetime is erased; `Finish` below withdraws the round or
        // waits for the helper that took it before `job` can go out of scope, on
        // return and on unwind.
        let erased = Job(unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize) + Sync + '_),
                *const (dyn Fn(usize) + Sync + 'static),
            >(job)
        });
        let finish = Finish(self);
        for h in &self.helpers {
            // (a helper's panic in a round whose caller panicked too was not re-raised)
            h.mail.panicked.store(false, Ordering::SeqCst);
            *lock(&h.mail.job) = Some(erased);
            h.mail.state.store(POSTED, Ordering::SeqCst);
            if let Some(handle) = &h.handle {
                handle.thread().unpark();
            }
        }
        job(0);
        drop(finish);
        if self
            .helpers
            .iter()
            .any(|h| h.mail.panicked.swap(false, Ordering::SeqCst))
        {
            panic!("a rollout thread panicked");
        }
    }

    fn workspace(&self, t: usize) -> MutexGuard<'_, InferWorkspace<f32>> {
        lock(&self.workspaces[t])
    }
}

/// Withdraws every round no helper took, and waits (spinning) for those taken.
struct Finish<'a>(&'a SlotPool);

impl Drop for Finish<'_> {
    fn drop(&mut self) {
        for h in &self.0.helpers {
            let st = &h.mail.state;
            if st
                .compare_exchange(POSTED, WITHDRAWN, Ordering::SeqCst, Ordering::SeqCst)
                .is_ok()
            {
                continue;
            }
            let mut spins = 0u32;
            while st.load(Ordering::Acquire) == TAKEN {
                spins = spins.saturating_add(1);
                if spins < 1 << 16 {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
            }
        }
    }
}

impl Drop for SlotPool {
    fn drop(&mut self) {
        for h in &mut self.helpers {
            h.mail.stop.store(true, Ordering::SeqCst);
            if let Some(handle) = h.handle.take() {
                handle.thread().unpark();
                let _ = handle.join();
            }
        }
    }
}

/// A helper: spin for a posted round (park after [`SPIN_WINDOW`]), take it, run it.
fn helper_loop(mail: &Mailbox, t: usize) {
    loop {
        let idle_since = Instant::now();
        let mut spins = 0u32;
        loop {
            if mail.stop.load(Ordering::SeqCst) {
                return;
            }
            if mail.state.load(Ordering::SeqCst) == POSTED
                && mail
                    .state
                    .compare_exchange(POSTED, TAKEN, Ordering::SeqCst, Ordering::SeqCst)
                    .is_ok()
            {
                break;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(256) && idle_since.elapsed() > SPIN_WINDOW {
                // `unpark` comes after a post, so a round posted now is not missed.
                std::thread::park();
            } else {
                std::hint::spin_loop();
            }
        }
        let job = lock(&mail.job).expect("a posted round has its job");
        // SAFETY: the round is TAKEN, so the caller waits for it to end before the
        // job goes out of scope.
        let f = unsafe { &*job.0 };
        if catch_unwind(AssertUnwindSafe(|| f(t))).is_err() {
            mail.panicked.store(true, Ordering::SeqCst);
        }
        mail.state.store(IDLE, Ordering::Release);
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A slice whose disjoint ranges are handed to different threads.
struct Disjoint<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: callers hand each element to one thread at a time (`range`'s contract).
unsafe impl<T: Send> Sync for Disjoint<'_, T> {}

impl<'a, T> Disjoint<'a, T> {
    fn new(s: &'a mut [T]) -> Self {
        Disjoint {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _borrow: std::marker::PhantomData,
        }
    }

    /// `s[start..start+len]`. SAFETY: no other live reference overlaps it.
    #[allow(clippy::mut_from_ref)]
    unsafe fn range(&self, start: usize, len: usize) -> &'a mut [T] {
        assert!(start + len <= self.len, "range inside the slice");
        std::slice::from_raw_parts_mut(self.ptr.add(start), len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{ActorCritic, ActorCriticConfig};

    fn workspace() -> impl Fn() -> InferWorkspace<f32> {
        let net = ActorCritic::layout(ActorCriticConfig {
            grid: 8,
            conv1: 2,
            conv2: 2,
            cnn_out: 4,
            n_feat: 10,
            mlp: 4,
            gat_width: 4,
            hidden: 4,
            ..Default::default()
        });
        move || net.workspace()
    }

    /// The thread running this: 0 for the caller, t for helper `uavmec-slot-t`.
    fn who() -> f32 {
        std::thread::current()
            .name()
            .and_then(|n| n.strip_prefix("uavmec-slot-"))
            .map_or(0.0, |t| t.parse::<f32>().unwrap())
    }

    #[test]
    fn every_uav_once_with_its_own_row() {
        for threads in 1..=4 {
            let pool = SlotPool::new(threads, workspace());
            assert_eq!(pool.threads(), threads);
            for n in [0usize, 1, 3, 10] {
                let mut out = vec![f32::NAN; n * 3];
                pool.rows(&mut out, 3, |m, _, row| {
                    assert!(row.iter().all(|x| x.is_nan()), "row {m} visited twice");
                    row.copy_from_slice(&[m as f32, who(), 7.0]);
                });
                let mut items = vec![(usize::MAX, f32::NAN); n];
                pool.items(&mut items, |m, _, it| {
                    assert_eq!(it.0, usize::MAX, "item {m} visited twice");
                    *it = (m, who());
                });
                for m in 0..n {
                    let (row, it) = (&out[3 * m..3 * m + 3], items[m]);
                    assert_eq!(
                        (row[0], row[2], it.0),
                        (m as f32, 7.0, m),
                        "{threads} threads"
                    );
                    assert!(row[1] < threads as f32 && it.1 < threads as f32);
                }
                // an idle helper parks; the next round wakes it
                std::thread::sleep(2 * SPIN_WINDOW);
            }
        }
    }

    #[test]
    fn each_thread_keeps_its_own_workspace_and_helpers_share_the_work() {
        let pool = SlotPool::new(3, workspace());
        let mut seen = vec![(f32::NAN, 0usize); 64];
        let mut helped = false;
        // until a helper has taken a share (at once when idle; later on a loaded machine)
        let deadline = Instant::now() + Duration::from_secs(20);
        while !helped && Instant::now() < deadline {
            pool.items(&mut seen, |_, ws, s| {
                std::hint::black_box((0..2000).sum::<usize>());
                *s = (who(), ws as *const InferWorkspace<f32> as usize);
            });
            for &(t, addr) in &seen {
                for &(u, other) in &seen {
                    assert_eq!(t == u, addr == other, "threads {t} and {u}, workspaces");
                }
            }
            helped |= seen.iter().any(|&(t, _)| t > 0.0);
        }
        assert!(helped, "no helper took a share in 20 s");
    }

    #[test]
    fn a_round_no_helper_takes_is_withdrawn_and_done_by_the_caller() {
        let mut pool = SlotPool::new(2, workspace());
        // stop the helper, as if it were never scheduled again
        let h = &mut pool.helpers[0];
        h.mail.stop.store(true, Ordering::SeqCst);
        let handle = h.handle.take().unwrap();
        handle.thread().unpark();
        handle.join().unwrap();
        let mut v = vec![(usize::MAX, f32::NAN); 5];
        pool.items(&mut v, |m, _, x| *x = (m, who()));
        assert_eq!(v, (0..5).map(|m| (m, 0.0)).collect::<Vec<_>>());
        assert_eq!(pool.helpers[0].mail.state.load(Ordering::SeqCst), WITHDRAWN);
    }

    #[test]
    fn a_panic_on_any_thread_reaches_the_caller_after_every_claim_is_done() {
        let pool = SlotPool::new(2, workspace());
        for on_helper in [true, false] {
            for _ in 0..20 {
                let mut v = vec![0usize; 8];
                let r = catch_unwind(AssertUnwindSafe(|| {
                    pool.items(&mut v, |m, _, x| {
                        std::hint::black_box((0..5000).sum::<usize>());
                        assert!(m != 3 || (who() > 0.0) != on_helper, "boom");
                        *x = m + 1;
                    })
                }));
                // UAV 3 panics only on one side: either it did, and the panic arrived,
                // or the other side ran it. Claims after a panic may be left undone,
                // but none is still running once the call has returned.
                assert_eq!(r.is_err(), v[3] == 0, "panic lost or invented: {v:?}");
                assert!((0..8).all(|m| v[m] == 0 || v[m] == m + 1), "{v:?}");
                let snapshot = v.clone();
                std::thread::sleep(Duration::from_millis(2));
                assert_eq!(v, snapshot, "a claim ran on after the call returned");
            }
        }
        let mut v = vec![0usize; 4];
        pool.items(&mut v, |m, _, x| *x = m);
        assert_eq!(v, [0, 1, 2, 3], "the pool works after the panics");
    }
}
