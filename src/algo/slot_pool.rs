//! The rollout's threads: steps 1–4 of a slot (encode, two GAT rounds, heads) run
//! one UAV at a time, each UAV with its own weights and inputs, so the fleet splits
//! over the threads in equal contiguous shares (thread t takes UAVs
//! `t·s .. (t+1)·s`, `s = ⌈M / threads⌉`). Each thread owns one inference workspace
//! (pure scratch), so a UAV's numbers do not depend on which thread computed it, nor
//! on the thread count.
//!
//! A slot is ≈ 0.25 ms of work in four phases, so the helpers are persistent and
//! spin between phases: a thread spawn per phase costs ≈ 57 µs here, and waking a
//! sleeping thread on these VMs costs about as much (a rayon pool, tried first, lost
//! the gain after every update for that reason; docs/PERFORMANCE.md). A helper parks
//! after [`SPIN_WINDOW`] without work, so it gives its core back to the PPO update.

use crate::nn::InferWorkspace;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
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

/// A lifetime-erased `&(dyn Fn(usize) + Sync)`: valid from the round it is posted in
/// until the helper reports that round done ([`SlotPool::run`] waits for that).
#[derive(Clone, Copy)]
struct Job(*const (dyn Fn(usize) + Sync + 'static));
// SAFETY: the pointee is `Sync`, and `run` keeps it alive while a helper uses it.
unsafe impl Send for Job {}

struct Mailbox {
    job: Mutex<Option<Job>>,
    /// Rounds posted by the caller / finished by the helper.
    posted: AtomicU64,
    done: AtomicU64,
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
                    posted: AtomicU64::new(0),
                    done: AtomicU64::new(0),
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

    /// Threads the fleet is split over.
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
        self.shares(n, &|m, ws| {
            // SAFETY: UAV m belongs to one share, so row m is touched by one thread.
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
        self.shares(n, &|m, ws| {
            // SAFETY: as in `rows`.
            f(m, ws, unsafe { &mut items.range(m, 1)[0] })
        });
    }

    /// `f(m, ws_t)` for every m < n, thread t taking its contiguous share.
    fn shares(&self, n: usize, f: &(dyn Fn(usize, &mut InferWorkspace<f32>) + Sync)) {
        let share = n.div_ceil(self.threads()).max(1);
        self.run(&|t| {
            let mut ws = self.workspace(t);
            for m in (t * share)..((t + 1) * share).min(n) {
                f(m, &mut ws);
            }
        });
    }

    /// `job(t)` on every thread t (0 is the caller's, the others are the helpers);
    /// returns when all are done. A panic in any of them is re-raised here.
    pub fn run(&self, job: &(dyn Fn(usize) + Sync)) {
        if self.helpers.is_empty() {
            return job(0);
        }
        // SAFETY: only the lifetime is erased; `Finish` below waits for every helper to
        // finish this round before `job` can go out of scope, on return and on unwind.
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
            h.mail.posted.fetch_add(1, Ordering::SeqCst);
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

/// Waits (spinning) until every helper has finished the round it was posted.
struct Finish<'a>(&'a SlotPool);

impl Drop for Finish<'_> {
    fn drop(&mut self) {
        for h in &self.0.helpers {
            let want = h.mail.posted.load(Ordering::SeqCst);
            let mut spins = 0u32;
            while h.mail.done.load(Ordering::Acquire) < want {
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

/// A helper: spin for the next round (park after [`SPIN_WINDOW`]), run it, report it.
fn helper_loop(mail: &Mailbox, t: usize) {
    let mut seen = 0u64;
    loop {
        let idle_since = Instant::now();
        let mut spins = 0u32;
        loop {
            if mail.stop.load(Ordering::SeqCst) {
                return;
            }
            if mail.posted.load(Ordering::SeqCst) > seen {
                break;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(256) && idle_since.elapsed() > SPIN_WINDOW {
                // `unpark` after `posted` is raised, so a round posted now is not missed.
                std::thread::park();
            } else {
                std::hint::spin_loop();
            }
        }
        seen += 1;
        let job = lock(&mail.job).expect("a posted round has its job");
        // SAFETY: the caller waits for `done >= seen` before the job goes out of scope.
        let f = unsafe { &*job.0 };
        if catch_unwind(AssertUnwindSafe(|| f(t))).is_err() {
            mail.panicked.store(true, Ordering::SeqCst);
        }
        mail.done.store(seen, Ordering::Release);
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
    fn every_uav_once_with_its_own_row_on_its_share_s_thread() {
        for threads in 1..=4 {
            let pool = SlotPool::new(threads, workspace());
            assert_eq!(pool.threads(), threads);
            for n in [0usize, 1, 3, 10] {
                let share = n.div_ceil(threads).max(1);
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
                    let t = (m / share) as f32;
                    assert_eq!(
                        out[3 * m..3 * m + 3],
                        [m as f32, t, 7.0],
                        "{threads} threads, n {n}"
                    );
                    assert_eq!(items[m], (m, t), "{threads} threads, n {n}");
                }
                // an idle helper parks; the next round wakes it
                std::thread::sleep(2 * SPIN_WINDOW);
            }
        }
    }

    #[test]
    fn each_thread_keeps_its_own_workspace() {
        let pool = SlotPool::new(3, workspace());
        let mut seen = vec![0usize; 9];
        for _ in 0..2 {
            pool.items(&mut seen, |m, ws, s| {
                let addr = ws as *const InferWorkspace<f32> as usize;
                assert!(*s == 0 || *s == addr, "UAV {m} got another workspace");
                *s = addr;
            });
        }
        let mut distinct = seen.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), 3, "one workspace per share: {seen:?}");
    }

    #[test]
    fn a_panic_on_any_thread_reaches_the_caller_after_every_share_is_done() {
        let pool = SlotPool::new(2, workspace());
        let mut v = vec![0usize; 4];
        let helper = catch_unwind(AssertUnwindSafe(|| {
            pool.items(&mut v, |m, _, x| {
                assert_ne!(m, 3, "boom on the helper");
                *x = m + 1;
            })
        }));
        assert!(helper.is_err(), "the helper's panic was lost");
        assert_eq!(v[..3], [1, 2, 3]);
        let caller = catch_unwind(AssertUnwindSafe(|| {
            pool.items(&mut v, |m, _, x| {
                assert_ne!(m, 0, "boom on the caller");
                *x = m + 10;
            })
        }));
        assert!(caller.is_err(), "the caller's panic was lost");
        assert_eq!(
            v[2..],
            [12, 13],
            "the helper's share finished before the unwind"
        );
        pool.items(&mut v, |m, _, x| *x = m);
        assert_eq!(v, [0, 1, 2, 3], "the pool works after the panics");
    }
}
