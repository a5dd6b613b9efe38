//! The machine's own arithmetic peak: a loop of independent f32 fused
//! multiply-adds on the widest vectors the CPU has (AVX-512F, else AVX2 + FMA,
//! detected at run time), so a benchmark can state how far a kernel is from
//! the physical limit. Twelve accumulators cover the FMA latency of two ports.

use std::time::Instant;

/// The measured peak.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PeakResult {
    /// Always `"peak"`.
    pub bench: &'static str,
    /// `fma_avx512`, `fma_avx2` or `scalar` (no vector FMA found).
    #[serde(rename = "impl")]
    pub impl_name: &'static str,
    /// Threads running the loop at once.
    pub threads: usize,
    /// f32 GFLOP/s (an FMA counts 2), the best of the timed repeats.
    pub gflops: f64,
    /// Wall seconds of the best repeat.
    pub seconds: f64,
}

const ACC: usize = 12;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn loop_avx512(iters: u64) -> f32 {
    use std::arch::x86_64::*;
    let a = _mm512_set1_ps(0.999_999);
    let b = _mm512_set1_ps(1e-7);
    let mut acc = [_mm512_set1_ps(1.0); ACC];
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = _mm512_fmadd_ps(*x, a, b);
        }
    }
    acc.iter().map(|&x| _mm512_reduce_add_ps(x)).sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn loop_avx2(iters: u64) -> f32 {
    use std::arch::x86_64::*;
    let a = _mm256_set1_ps(0.999_999);
    let b = _mm256_set1_ps(1e-7);
    let mut acc = [_mm256_set1_ps(1.0); ACC];
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = _mm256_fmadd_ps(*x, a, b);
        }
    }
    let mut out = [0f32; 8];
    let mut s = _mm256_setzero_ps();
    for x in acc {
        s = _mm256_add_ps(s, x);
    }
    _mm256_storeu_ps(out.as_mut_ptr(), s);
    out.iter().sum()
}

fn loop_scalar(iters: u64) -> f32 {
    let mut acc = [1.0f32; ACC];
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = *x * 0.999_999 + 1e-7;
        }
    }
    acc.iter().sum()
}

/// The peak loops, widest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Loop {
    /// 16 f32 lanes, AVX-512F.
    Avx512,
    /// 8 f32 lanes, AVX2 + FMA.
    Avx2,
    /// 1 lane, plain multiply-add (no vector FMA found).
    Scalar,
}

impl Loop {
    /// Its name in [`PeakResult::impl_name`].
    fn name(self) -> &'static str {
        match self {
            Loop::Avx512 => "fma_avx512",
            Loop::Avx2 => "fma_avx2",
            Loop::Scalar => "scalar",
        }
    }

    /// f32 lanes of one vector FMA.
    fn lanes(self) -> usize {
        match self {
            Loop::Avx512 => 16,
            Loop::Avx2 => 8,
            Loop::Scalar => 1,
        }
    }
}

/// The loop for a CPU with these features: AVX-512F first, else AVX2 with FMA
/// (both needed), else scalar.
fn select(avx512f: bool, avx2: bool, fma: bool) -> Loop {
    if avx512f {
        Loop::Avx512
    } else if avx2 && fma {
        Loop::Avx2
    } else {
        Loop::Scalar
    }
}

/// The widest loop this CPU runs, and the function that runs it.
fn kernel() -> (Loop, fn(u64) -> f32) {
    #[cfg(target_arch = "x86_64")]
    {
        let chosen = select(
            is_x86_feature_detected!("avx512f"),
            is_x86_feature_detected!("avx2"),
            is_x86_feature_detected!("fma"),
        );
        match chosen {
            // SAFETY: the feature was detected at run time.
            Loop::Avx512 => (chosen, |n| unsafe { loop_avx512(n) }),
            // SAFETY: the features were detected at run time.
            Loop::Avx2 => (chosen, |n| unsafe { loop_avx2(n) }),
            Loop::Scalar => (chosen, loop_scalar),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    (Loop::Scalar, loop_scalar)
}

/// f32 FMA peak of `threads` threads at once, GFLOP/s: iterations are grown
/// until one run takes ≥ `min_seconds` / 4, then the best of 4 runs is kept.
pub fn fma_peak(threads: usize, min_seconds: f64) -> PeakResult {
    let threads = threads.max(1);
    let (chosen, f) = kernel();
    let run = |iters: u64| -> f64 {
        let t = Instant::now();
        std::thread::scope(|sc| {
            for _ in 0..threads {
                sc.spawn(move || std::hint::black_box(f(std::hint::black_box(iters))));
            }
        });
        t.elapsed().as_secs_f64()
    };
    measure(chosen.name(), chosen.lanes(), threads, min_seconds, run)
}

/// [`fma_peak`]'s arithmetic, given `run(iters)` → wall seconds of one run of
/// `threads` loops: iterations doubled from 2^16 until a run takes
/// ≥ `min_seconds / 4` (at most 2^40), then the best of 4 runs.
fn measure(
    name: &'static str,
    lanes: usize,
    threads: usize,
    min_seconds: f64,
    mut run: impl FnMut(u64) -> f64,
) -> PeakResult {
    let mut iters = 1u64 << 16;
    while run(iters) < min_seconds / 4.0 && iters < 1 << 40 {
        iters *= 2;
    }
    let best = (0..4).map(|_| run(iters)).fold(f64::INFINITY, f64::min);
    let flops = 2.0 * (ACC * lanes) as f64 * iters as f64 * threads as f64;
    PeakResult {
        bench: "peak",
        impl_name: name,
        threads,
        gflops: (flops / best / 1e7).round() / 100.0,
        seconds: (best * 1e6).round() / 1e6,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One accumulator after `iters` steps of `x = x·a + b` from 1, in f32
    /// (`fused`: one rounding per step, as an FMA).
    fn recurrence(iters: u64, fused: bool) -> f32 {
        let (a, b) = (0.999_999f32, 1e-7f32);
        let mut x = 1.0f32;
        for _ in 0..iters {
            x = if fused { x.mul_add(a, b) } else { x * a + b };
        }
        x
    }

    #[test]
    fn each_loop_returns_the_sum_of_its_accumulators() {
        // 10^5 steps move x from 1 to ≈ 0.914 (a^n + b(1 − a^n)/(1 − a)); a wrong
        // operator or constant moves it by ≥ 1 %.
        let n = 100_000;
        let close = |got: f32, want: f32| (got - want).abs() <= 1e-6 * want;
        let x = recurrence(n, false);
        assert!((0.91..0.92).contains(&x), "{x}");
        assert!(close(loop_scalar(n), (ACC as f32) * x));
        #[cfg(target_arch = "x86_64")]
        {
            let x = recurrence(n, true);
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                // SAFETY: the features were detected at run time.
                let got = unsafe { loop_avx2(n) };
                assert!(close(got, (ACC * 8) as f32 * x), "{got}");
            }
            if is_x86_feature_detected!("avx512f") {
                // SAFETY: the feature was detected at run time.
                let got = unsafe { loop_avx512(n) };
                assert!(close(got, (ACC * 16) as f32 * x), "{got}");
            }
        }
    }

    #[test]
    fn iterations_double_until_a_run_takes_a_quarter_of_the_budget() {
        // 1 ns per iteration: 0.4 s / 4 needs 10^8 iterations, so 2^27; 96 lanes × 2 flops
        // per ns on 3 threads is 576 GFLOP/s
        // each fake clock fails fast if the doubling does not end (≤ 25 doublings + 4 runs)
        let mut calls = 0;
        let r = measure("t", 8, 3, 0.4, |n| {
            calls += 1;
            assert!(calls <= 29, "the doubling does not end");
            n as f64 * 1e-9
        });
        assert_eq!(r.seconds, 0.134218); // 2^27 ns
        assert_eq!(r.gflops, 576.0);
        assert_eq!((r.impl_name, r.threads), ("t", 3));
        // a run of exactly a quarter stops the doubling (2^20 iterations take 1 s)
        let mut seen = Vec::new();
        let r = measure("t", 1, 1, 4.0, |n| {
            seen.push(n);
            assert!(seen.len() <= 29, "the doubling does not end");
            n as f64 / (1u64 << 20) as f64
        });
        assert_eq!(r.seconds, 1.0);
        assert_eq!(seen.iter().filter(|&&n| n < 1 << 20).count(), 4); // 2^16 … 2^19
        assert!(seen[4..].iter().all(|&n| n == 1 << 20)); // the last probe, then 4 timed
        assert_eq!(seen.len(), 9);
        // a clock that never advances stops at 2^40 iterations
        let (mut last, mut calls) = (0, 0);
        measure("t", 1, 1, 1.0, |n| {
            calls += 1;
            assert!(calls <= 29, "the doubling does not end");
            last = n;
            0.0
        });
        assert_eq!(last, 1 << 40);
        assert_eq!(calls, 25 + 4); // 2^16 … 2^40, then 4 timed runs
    }

    #[test]
    fn the_widest_loop_with_all_its_features_is_chosen() {
        for bits in 0..8u8 {
            let (avx512f, avx2, fma) = (bits & 4 != 0, bits & 2 != 0, bits & 1 != 0);
            let want = match (avx512f, avx2 && fma) {
                (true, _) => "fma_avx512",
                (false, true) => "fma_avx2",
                (false, false) => "scalar",
            };
            assert_eq!(
                select(avx512f, avx2, fma).name(),
                want,
                "{avx512f} {avx2} {fma}"
            );
        }
        let lanes: Vec<usize> = [Loop::Avx512, Loop::Avx2, Loop::Scalar]
            .iter()
            .map(|l| l.lanes())
            .collect();
        assert_eq!(lanes, [16, 8, 1]);
        #[cfg(target_arch = "x86_64")]
        assert_eq!(
            kernel().0,
            select(
                is_x86_feature_detected!("avx512f"),
                is_x86_feature_detected!("avx2"),
                is_x86_feature_detected!("fma"),
            )
        );
    }
}
