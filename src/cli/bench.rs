//! `uavmec bench`: prints one JSON object per line, named as the PyTorch peer
//! `bench/torch_policy.py` names its figures (`rollout_step`, `ppo_update`, `episode_estimate`,
//! `gemm`), plus the simulator's throughput (`env`).

use super::CliError;
use uavmec::env::bench as env_bench;
use uavmec::experiments::bench as net_bench;
use uavmec::tensor::bench_gemm;

/// Arguments of `uavmec bench`.
#[derive(clap::Args)]
pub struct Args {
    /// Comma list of sections: peak,params,network,rollout,ppo,episode,products,gemm,env
    /// (`peak` = this machine's f32 FMA peak on 1 and --threads threads;
    /// `network` = fwd+bwd per sample at batch 10 and 100; `products` = one
    /// update's counted FLOPs and its gemm shapes timed alone).
    #[arg(
        long,
        default_value = "peak,params,network,rollout,ppo,episode,products,gemm,env"
    )]
    pub sections: String,
    /// Only the simulator benchmark (same as `--sections env`).
    #[arg(long)]
    pub env: bool,
    /// Threads for the 10-agent PPO update.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Repeats per timing (the median is reported).
    #[arg(long, default_value_t = 7)]
    pub repeats: usize,
    /// Seed of the synthetic data.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

const SECTIONS: [&str; 9] = [
    "peak", "params", "network", "rollout", "ppo", "episode", "products", "gemm", "env",
];

fn emit<T: serde::Serialize>(v: &T) {
    println!(
        "{}",
        serde_json::to_string(v).expect("bench results are plain data")
    );
}

/// Runs the subcommand.
pub fn run(args: Args) -> Result<(), CliError> {
    let wanted: Vec<String> = if args.env {
        vec!["env".into()]
    } else {
        args.sections
            .split(',')
            .map(|s| s.trim().to_string())
            .collect()
    };
    for s in &wanted {
        if !SECTIONS.contains(&s.as_str()) {
            return Err(CliError::usage(format!(
                "unknown bench section `{s}`; allowed: {}",
                SECTIONS.join(",")
            )));
        }
    }
    if args.threads == 0 || args.repeats == 0 {
        return Err(CliError::usage(
            "--threads and --repeats must be at least 1",
        ));
    }
    let has = |s: &str| wanted.iter().any(|w| w == s);
    let opts = net_bench::BenchOptions {
        repeats: args.repeats,
        threads: args.threads,
        seed: args.seed,
        ..Default::default()
    };
    emit(&serde_json::json!({"bench": "host", "impl": "uavmec",
        "crate_version": env!("CARGO_PKG_VERSION"),
        "os_cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "threads": args.threads}));
    if has("peak") {
        emit(&uavmec::tensor::fma_peak(1, 0.5));
        if args.threads > 1 {
            emit(&uavmec::tensor::fma_peak(args.threads, 0.5));
        }
    }
    if has("params") {
        let total = uavmec::nn::ActorCritic::new::<f32>(Default::default(), 0)
            .1
            .num_scalars();
        emit(&serde_json::json!({"bench": "params", "impl": "uavmec", "total": total}));
    }
    if has("network") {
        for (b, f) in [(10, false), (10, true), (100, false), (100, true)] {
            emit(&net_bench::network_fwd_bwd(b, f, &opts));
        }
    }
    let mut ro = None;
    if has("rollout") || has("episode") {
        let r = net_bench::rollout_step(&opts);
        emit(&r);
        ro = Some(r);
    }
    let mut pp = None;
    if has("ppo") || has("episode") {
        let one = net_bench::ppo_update(&opts);
        emit(&one);
        let ten = net_bench::ppo_update_10(&opts);
        emit(&ten);
        pp = Some((one, ten));
    }
    if has("episode") {
        let (ro, (one, ten)) = (ro.expect("rollout ran"), pp.expect("ppo ran"));
        let slot_s = ro.us_per_slot * 1e-6;
        emit(&net_bench::episode_estimate(
            "uavmec_1thread",
            1,
            slot_s,
            10.0 * one.ms_per_update * 1e-3,
        ));
        emit(&net_bench::episode_estimate(
            "uavmec_updates_on_threads",
            args.threads,
            slot_s,
            ten.ms_per_10_updates * 1e-3,
        ));
    }
    if has("products") {
        let (rows, summary) = net_bench::update_products(&opts);
        for r in &rows {
            emit(r);
        }
        emit(&summary);
    }
    if has("gemm") {
        for r in bench_gemm(&[64, 128, 256, 512, 1024], 0.3) {
            emit(
                &serde_json::json!({"bench": "gemm", "lib": r.via, "threads": 1,
                "n": r.n, "dtype": "f32", "gflops": (r.gflops * 10.0).round() / 10.0}),
            );
        }
    }
    if has("env") {
        for (m, n) in [(10, 50), (100, 1000)] {
            let r = env_bench::bench_env(m, n, 200_000 / m.max(1), args.seed);
            emit(&serde_json::json!({"bench": "env_step", "impl": "uavmec", "result": r}));
        }
    }
    Ok(())
}
