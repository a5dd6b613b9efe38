//! Declarative figure plans: which training and evaluation points a figure
//! needs and how [`super::merge`] draws it. Plans are pure functions of the
//! figure id and the [`Scale`], so `reproduce`, `--shard` workers and `merge`
//! all see the same points.

use super::{merge_json, EvalKind, EvalSpec, PlayerSpec, Scale, TrainSpec};
use crate::algo::config::{AlgoName, RunConfig};
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// Every figure id, in `--all` order.
pub const FIGURES: [&str; 17] = [
    "6",
    "7",
    "8",
    "9",
    "10",
    "11",
    "12",
    "13",
    "14",
    "15",
    "robust-ground",
    "robust-links",
    "reward-scale",
    "literal",
    "tradeoff",
    "gat2x2",
    "sensing",
];

/// Figures `--fig` accepts that `--all` leaves out: `ablation` (issue 5's
/// one-ingredient-at-a-time check of the defaults, docs/TUNING.md).
pub const EXTRA_FIGURES: [&str; 1] = ["ablation"];

/// The learners of the headline curves (Fig. 6–8), each also tested on its
/// seeds' test episodes; EPS-PPO (no GAT) is also the 2×2's GAT-off, nav-on cell.
pub const HEADLINE: [AlgoName; 5] = [
    AlgoName::GatEpsPpo,
    AlgoName::EpsPpo,
    AlgoName::Maddpg,
    AlgoName::Ippo,
    AlgoName::Mappo,
];

/// The learners of the reward-scale figure (session 7's four).
pub const REWARD_SCALE_LEARNERS: [AlgoName; 4] = [
    AlgoName::GatEpsPpo,
    AlgoName::Maddpg,
    AlgoName::Ippo,
    AlgoName::Mappo,
];

/// Suffix of a learner's test-episode row in a learning-curve figure's table
/// (`GAT-EPS-PPO (test)`): tabulated, not drawn.
pub const TEST_SUFFIX: &str = " (test)";

/// The heuristic references (SPEC §4, and `voronoi-greedy`: greedy with the
/// default navigation target, docs/ENVIRONMENT.md).
pub const REFERENCES: [&str; 4] = ["hover", "greedy", "voronoi-greedy", "oracle"];

/// The legend name of a learner.
pub fn label(a: AlgoName) -> &'static str {
    match a {
        AlgoName::GatEpsPpo => "GAT-EPS-PPO",
        AlgoName::EpsPpo => "EPS-PPO",
        AlgoName::PsPpo => "PS-PPO",
        AlgoName::Ippo => "IPPO",
        AlgoName::Mappo => "MAPPO",
        AlgoName::Maddpg => "MADDPG",
    }
}

/// A column of `metrics.csv` / an eval score, with its axis label.
#[derive(Clone, Debug, PartialEq)]
pub struct Metric {
    /// Column name (`processed_pct`, `collisions`, …; docs/RUNS.md).
    pub column: &'static str,
    /// Axis label.
    pub label: &'static str,
    /// Values the quantity can take (a figure's band and axis stay inside).
    pub bounds: (f64, f64),
}

const fn metric(column: &'static str, label: &'static str, bounds: (f64, f64)) -> Metric {
    Metric {
        column,
        label,
        bounds,
    }
}

const COUNT: (f64, f64) = (0.0, f64::INFINITY);

/// Processed-task % (Fig. 7, 11–13).
pub const PROCESSED: Metric = metric("processed_pct", "processed tasks (%)", (0.0, 100.0));
/// Collisions per episode (Fig. 8, 12).
pub const COLLISIONS: Metric = metric("collisions", "collisions per episode", COUNT);
/// Sum discounted reward as trained on (Fig. 6, panel b): eq. 19 plus the
/// shaping terms (new-cell bonus; abandon charge, 0 by default).
pub const DISCOUNTED: Metric = metric(
    "return_discounted",
    "shaped return (eq. 19 + new-cell bonus)",
    (f64::NEG_INFINITY, f64::INFINITY),
);
/// Sum discounted reward of eq. 19 alone, the paper's Fig. 6 (panel a).
pub const DISCOUNTED_EQ19: Metric = metric(
    "return_eq19_discounted",
    "sum discounted reward (eq. 19, no shaping)",
    (f64::NEG_INFINITY, f64::INFINITY),
);
/// Energy per processed task (Fig. 14).
pub const ENERGY_PER_TASK: Metric =
    metric("energy_per_task_j", "energy per processed task (J)", COUNT);
/// Total energy (Fig. 15).
pub const ENERGY: Metric = metric("energy_j", "total energy per episode (J)", COUNT);

/// A learning-curve series: one training point per seed.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveSeries {
    /// Legend name.
    pub label: String,
    /// Training keys, one per seed.
    pub runs: Vec<String>,
}

/// A sweep series: at each x, one evaluation point per seed.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSeries {
    /// Legend name.
    pub label: String,
    /// `(x, eval keys per seed)`.
    pub points: Vec<(f64, Vec<String>)>,
}

/// How a figure is drawn from its points.
#[derive(Clone, Debug, PartialEq)]
pub enum Draw {
    /// Learning curves (mean over seeds of the trailing mean, ± std shaded),
    /// heuristic references as flat lines (their test mean).
    Curves {
        /// One SVG per metric.
        metrics: Vec<Metric>,
        /// Learners.
        series: Vec<CurveSeries>,
        /// `(label, eval keys per seed)` of the heuristics.
        refs: Vec<(String, Vec<String>)>,
        /// `(label, eval keys per seed)`: the learners' final models on their
        /// seeds' test episodes (the heuristics' seeds, so paired), tabulated
        /// as `<label> (test)` ([`TEST_SUFFIX`]); empty where not planned.
        tests: Vec<(String, Vec<String>)>,
    },
    /// y(x) over a sweep (mean over seeds of the test mean, ± std shaded).
    Sweep {
        /// x-axis label.
        x_label: &'static str,
        /// One SVG per metric.
        metrics: Vec<Metric>,
        /// Series.
        series: Vec<SweepSeries>,
    },
    /// Energy per task (y) against processed % (x), one curve per player over w1.
    Tradeoff {
        /// x of each point is w1 (w2 = 1 − w1).
        series: Vec<SweepSeries>,
    },
    /// Fig. 9: start positions and trajectories of one test episode.
    Trajectories {
        /// The trace evaluation.
        eval: String,
    },
    /// Fig. 10: coverage heat map of the same episode.
    Coverage {
        /// The trace evaluation.
        eval: String,
    },
}

/// One figure: its points and its drawing.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// `--fig` id (`7`, `robust-ground`, …).
    pub id: String,
    /// Title (the paper's caption, shortened).
    pub title: String,
    /// What the paper claims (for the table and docs).
    pub claim: String,
    /// Training points.
    pub trains: Vec<TrainSpec>,
    /// Evaluation points.
    pub evals: Vec<EvalSpec>,
    /// Drawing.
    pub draw: Draw,
}

/// Spacing of the training seeds: seed index i trains with `train.seed = i · SEED_STRIDE`.
/// Episode seeds are hashes of (`train.seed`, k) (`env::runner::episode_seed`) and
/// tests use base `train.seed + 1,000,000`, so no two seeds share an episode; the
/// stride keeps every base seed (training and test) distinct.
pub const SEED_STRIDE: u64 = 10_000;

/// The training (and heuristic test) seed of seed index `i` in the tuning set
/// (`super::seeds::SeedSet::Tuning`; a plan uses its scale's seed set).
pub fn seed_of(i: u64) -> u64 {
    i * SEED_STRIDE
}

/// Builder: collects points without duplicates.
#[derive(Default)]
struct Points {
    trains: BTreeMap<String, TrainSpec>,
    evals: BTreeMap<String, EvalSpec>,
}

impl Points {
    /// Training point of seed index `seed` (train seed [`seed_of`]`(seed)`; the
    /// EPS family also gets `eps.init_seed` = that seed, so seeds differ in
    /// their initial weights, not only in their episodes).
    ///
    /// An overlay that leaves `algo`'s defaults unchanged (Fig. 13 at M = 10,
    /// the trade-off at the default w1) is the `default` point, so it is
    /// trained once and shared with the headline figures.
    fn train(&mut self, algo: AlgoName, tag: &str, overlay: Value, seed: u64, s: &Scale) -> String {
        let (tag, overlay) = if is_default_overlay(algo, &overlay) {
            ("default", json!({}))
        } else {
            (tag, overlay)
        };
        let seed = s.seed_set.seed(seed);
        let overlay = if algo.is_eps_family() {
            merge_json(&overlay, &json!({"algo": {"eps": {"init_seed": seed}}}))
        } else {
            overlay
        };
        let t = TrainSpec::new(algo, tag, overlay, seed, s.episodes);
        let k = t.key.clone();
        if let Some(old) = self.trains.get(&k) {
            assert_eq!(old, &t, "two training points share the key {k}");
        }
        self.trains.insert(k.clone(), t);
        k
    }

    fn eval(&mut self, e: EvalSpec) -> String {
        let k = e.key.clone();
        if let Some(old) = self.evals.get(&k) {
            assert_eq!(old, &e, "two evaluation points share the key {k}");
        }
        self.evals.insert(k.clone(), e);
        k
    }

    /// Evaluation of trained `run` with `overlay`.
    fn eval_trained(&mut self, run: &str, tag: &str, overlay: Value, s: &Scale) -> String {
        let e = EvalSpec::new(
            PlayerSpec::Trained(run.to_string()),
            tag,
            overlay,
            0,
            s.eval_episodes,
            EvalKind::Metrics,
        );
        self.eval(e)
    }

    /// Evaluations of heuristic `h` with `overlay` over `seeds` test-seed sets.
    fn eval_heuristic(
        &mut self,
        h: &str,
        tag: &str,
        overlay: Value,
        seeds: usize,
        s: &Scale,
    ) -> Vec<String> {
        (0..seeds as u64)
            .map(|seed| {
                self.eval(EvalSpec::new(
                    PlayerSpec::Heuristic(h.to_string()),
                    tag,
                    overlay.clone(),
                    s.seed_set.seed(seed),
                    s.eval_episodes,
                    EvalKind::Metrics,
                ))
            })
            .collect()
    }

    fn figure(self, id: &str, title: &str, claim: &str, draw: Draw) -> Figure {
        Figure {
            id: id.to_string(),
            title: title.to_string(),
            claim: claim.to_string(),
            trains: self.trains.into_values().collect(),
            evals: self.evals.into_values().collect(),
            draw,
        }
    }
}

/// The paper's literal reward/observation choices (SPEC §1–2): team credit,
/// w1 = w2 = 0.5, absolute map (normalized scale kept).
pub fn literal_overlay() -> Value {
    json!({"env": {"reward": {"credit": "team", "w1": 0.5, "w2": 0.5},
                   "obs": {"map_frame": "absolute"}}})
}

fn headline_runs(p: &mut Points, algos: &[AlgoName], seeds: usize, s: &Scale) -> Vec<CurveSeries> {
    algos
        .iter()
        .map(|&a| CurveSeries {
            label: label(a).to_string(),
            runs: (0..seeds as u64)
                .map(|seed| p.train(a, "default", json!({}), seed, s))
                .collect(),
        })
        .collect()
}

/// A learning-curve figure of processed % and collisions: one curve per
/// `(label, algo, tag, overlay)` variant over `s.seeds` seeds, heuristics as references.
fn variant_figure(
    mut p: Points,
    id: &str,
    title: &str,
    claim: &str,
    variants: Vec<(&str, AlgoName, &str, Value)>,
    s: &Scale,
) -> Figure {
    let series = variants
        .into_iter()
        .map(|(l, algo, tag, ov)| CurveSeries {
            label: l.to_string(),
            runs: (0..s.seeds as u64)
                .map(|seed| p.train(algo, tag, ov.clone(), seed, s))
                .collect(),
        })
        .collect();
    let refs = heuristic_refs(&mut p, json!({}), s.seeds, s);
    p.figure(
        id,
        title,
        claim,
        Draw::Curves {
            metrics: vec![PROCESSED, COLLISIONS],
            series,
            refs,
            tests: Vec::new(),
        },
    )
}

/// The paper's three choices that `literal` makes one at a time, as
/// `(literal label, ablation label, tag, overlay)`; shared with `ablation`, so
/// both train them once.
fn literal_changes() -> [(&'static str, &'static str, &'static str, Value); 3] {
    [
        (
            "team credit",
            "− own credit (team)",
            "team",
            json!({"env": {"reward": {"credit": "team"}}}),
        ),
        (
            // The trade-off's w1 = 0.5 point (same tag, so trained once).
            "w1 = w2 = 0.5",
            "− task weights (w 0.5/0.5)",
            "w1-0p5",
            json!({"env": {"reward": {"w1": 0.5, "w2": 0.5}}}),
        ),
        (
            "absolute map",
            "− ego map (absolute)",
            "absmap",
            json!({"env": {"obs": {"map_frame": "absolute"}}}),
        ),
    ]
}

fn heuristic_refs(
    p: &mut Points,
    overlay: Value,
    seeds: usize,
    s: &Scale,
) -> Vec<(String, Vec<String>)> {
    REFERENCES
        .iter()
        .map(|h| {
            (
                h.to_string(),
                p.eval_heuristic(h, "default", overlay.clone(), seeds, s),
            )
        })
        .collect()
}

/// A sweep over `xs` of the headline models of `algos`, all `s.headline_seeds`
/// of them (or, with `retrain`, of `s.seeds` models trained at each x), plus
/// the heuristics on the same seeds' test episodes.
fn sweep(
    p: &mut Points,
    algos: &[AlgoName],
    xs: &[f64],
    tag: &dyn Fn(f64) -> String,
    overlay: &dyn Fn(f64) -> Value,
    retrain: bool,
    s: &Scale,
) -> Vec<SweepSeries> {
    let mut out = Vec::new();
    let seeds = if retrain { s.seeds } else { s.headline_seeds };
    for &a in algos {
        let mut pts = Vec::new();
        for &x in xs {
            let keys = (0..seeds as u64)
                .map(|seed| {
                    let run = if retrain {
                        p.train(a, &tag(x), overlay(x), seed, s)
                    } else {
                        p.train(a, "default", json!({}), seed, s)
                    };
                    p.eval_trained(&run, &tag(x), overlay(x), s)
                })
                .collect();
            pts.push((x, keys));
        }
        out.push(SweepSeries {
            label: label(a).to_string(),
            points: pts,
        });
    }
    for h in REFERENCES {
        let pts = xs
            .iter()
            .map(|&x| (x, p.eval_heuristic(h, &tag(x), overlay(x), seeds, s)))
            .collect();
        out.push(SweepSeries {
            label: h.to_string(),
            points: pts,
        });
    }
    out
}

fn fmt_x(x: f64) -> String {
    let s = format!("{x}");
    s.replace('.', "p")
}

/// The plan of figure `id`, or `None` for an unknown id.
pub fn figure(id: &str, s: &Scale) -> Option<Figure> {
    let plan: fn(&str, &Scale) -> Figure = match id {
        "6" | "7" | "8" => fig_training_curves,
        "9" | "10" => fig_test_episode,
        "11" => fig_coverage_radius,
        "12" => fig_comm_radius,
        "13" | "14" | "15" => fig_fleet_size,
        "robust-ground" => fig_robust_ground,
        "robust-links" => fig_robust_links,
        "reward-scale" => fig_reward_scale,
        "literal" => fig_literal,
        "ablation" => fig_ablation,
        "tradeoff" => fig_tradeoff,
        "gat2x2" => fig_gat_2x2,
        "sensing" => fig_sensing,
        _ => return None,
    };
    Some(plan(id, s))
}

/// Fig. 6–8: the headline learners' training curves (one metric each), heuristics as references.
fn fig_training_curves(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let (m, title, claim) = match id {
        "6" => (
            vec![DISCOUNTED_EQ19, DISCOUNTED],
            "Fig. 6: sum discounted reward during training",
            "GAT-EPS-PPO converges faster than MADDPG and to a higher sum discounted reward",
        ),
        "7" => (
            vec![PROCESSED],
            "Fig. 7: processed tasks during training",
            "GAT-EPS-PPO ≈99 % within 100 episodes; MADDPG ≈92–93 %, slower, larger fluctuations",
        ),
        _ => (
            vec![COLLISIONS],
            "Fig. 8: collisions during training",
            "collision rate drops to ≈0 after ≈200 episodes",
        ),
    };
    let series = headline_runs(&mut p, &HEADLINE, s.headline_seeds, s);
    // Every model on its seed's test episodes, the heuristics on the same seeds'.
    let tests = series
        .iter()
        .map(|c| {
            let keys = c
                .runs
                .iter()
                .map(|r| p.eval_trained(r, "default", json!({}), s))
                .collect();
            (c.label.clone(), keys)
        })
        .collect();
    let refs = heuristic_refs(&mut p, json!({}), s.headline_seeds, s);
    p.figure(
        id,
        title,
        claim,
        Draw::Curves {
            metrics: m,
            series,
            refs,
            tests,
        },
    )
}

/// Fig. 9–10: trajectories and coverage of one test episode of GAT-EPS-PPO
/// (the first seed of the seed set: 0, or 5 000 000 000 on the evaluation seeds).
fn fig_test_episode(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let run = p.train(AlgoName::GatEpsPpo, "default", json!({}), 0, s);
    let e = p.eval(EvalSpec::new(
        PlayerSpec::Trained(run),
        "default",
        json!({}),
        0,
        1,
        EvalKind::Trace,
    ));
    if id == "9" {
        p.figure(
            id,
            "Fig. 9 (GAT-EPS-PPO, the first seed's model, test ep. 0)",
            "UAVs spread out and adjust trajectories to minimise overlap",
            Draw::Trajectories { eval: e },
        )
    } else {
        p.figure(
            id,
            "Fig. 10: coverage (GAT-EPS-PPO, the first seed's model, test ep. 0)",
            "the swarm covers the area comprehensively",
            Draw::Coverage { eval: e },
        )
    }
}

/// Fig. 11: processed tasks over the coverage radius R_cov.
fn fig_coverage_radius(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let gat = [AlgoName::GatEpsPpo];
    let xs: Vec<f64> = (1..=10).map(|i| 5.0 * i as f64).collect();
    let series = sweep(
        &mut p,
        &gat,
        &xs,
        &|x| format!("rcov{}", fmt_x(x)),
        &|x| json!({"env": {"r_cov_m": x}}),
        s.sweep_train,
        s,
    );
    p.figure(
        id,
        "Fig. 11: processed tasks vs coverage radius",
        "gains from 5 to 25 m, saturating near 100 % beyond ≈25 m",
        Draw::Sweep {
            x_label: "coverage radius R_cov (m)",
            metrics: vec![PROCESSED],
            series,
        },
    )
}

/// Fig. 12: processed tasks and collisions over the communication radius R_com.
fn fig_comm_radius(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let gat = [AlgoName::GatEpsPpo];
    let xs: Vec<f64> = (0..=10).map(|i| 10.0 * i as f64).collect();
    let series = sweep(
        &mut p,
        &gat,
        &xs,
        &|x| format!("rcom{}", fmt_x(x)),
        &|x| json!({"env": {"r_com_m": x}}),
        s.sweep_train,
        s,
    );
    p.figure(id, "Fig. 12: processed tasks and collisions vs communication radius",
             "collisions drop sharply 0→20 m; processed peaks just over 99 % at ≈60 m, slightly lower beyond",
             Draw::Sweep { x_label: "communication radius R_com (m)", metrics: vec![PROCESSED, COLLISIONS], series })
}

/// Fig. 13–15: specialised (and, Fig. 13, general M = 7) models over the fleet size M.
fn fig_fleet_size(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let xs: Vec<f64> = (1..=10).map(|m| m as f64).collect();
    let ov = |x: f64| json!({"env": {"num_uavs": x as usize}});
    let tag = |x: f64| format!("M{}", x as usize);
    let mut series = Vec::new();
    let spec: Vec<(f64, Vec<String>)> = xs
        .iter()
        .map(|&x| {
            let keys = (0..s.seeds as u64)
                .map(|seed| {
                    let run = p.train(AlgoName::GatEpsPpo, &tag(x), ov(x), seed, s);
                    p.eval_trained(&run, &tag(x), ov(x), s)
                })
                .collect();
            (x, keys)
        })
        .collect();
    series.push(SweepSeries {
        label: "GAT-EPS-PPO specialised (trained at M)".into(),
        points: spec,
    });
    if id == "13" {
        let gen: Vec<(f64, Vec<String>)> = xs
            .iter()
            .map(|&x| {
                let keys = (0..s.seeds as u64)
                    .map(|seed| {
                        let run = p.train(AlgoName::GatEpsPpo, "M7", ov(7.0), seed, s);
                        p.eval_trained(&run, &tag(x), ov(x), s)
                    })
                    .collect();
                (x, keys)
            })
            .collect();
        series.push(SweepSeries {
            label: "GAT-EPS-PPO general (trained at M=7)".into(),
            points: gen,
        });
    }
    for h in REFERENCES {
        let pts = xs
            .iter()
            .map(|&x| (x, p.eval_heuristic(h, &tag(x), ov(x), s.seeds, s)))
            .collect();
        series.push(SweepSeries {
            label: h.to_string(),
            points: pts,
        });
    }
    let (title, claim, m) = match id {
        "13" => (
            "Fig. 13: general (trained at M=7) vs specialised models",
            "specialised beats general for small fleets; the gap vanishes for large fleets",
            PROCESSED,
        ),
        "14" => (
            "Fig. 14: energy per processed task vs number of UAVs",
            "decreases with M, sharpest drop 1→3 UAVs, variance narrows",
            ENERGY_PER_TASK,
        ),
        _ => (
            "Fig. 15: total energy vs number of UAVs",
            "rises to a peak near M=6, then declines; variance narrows",
            ENERGY,
        ),
    };
    p.figure(
        id,
        title,
        claim,
        Draw::Sweep {
            x_label: "number of UAVs M",
            metrics: vec![m],
            series,
        },
    )
}

/// Robustness: k UAVs grounded at mid-episode.
fn fig_robust_ground(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let robust = [AlgoName::GatEpsPpo, AlgoName::Maddpg, AlgoName::Ippo];
    let xs: Vec<f64> = (0..=5).map(|k| k as f64).collect();
    let half = 40; // T/2 at Table II's T = 80
    let series = sweep(
        &mut p,
        &robust,
        &xs,
        &|x| format!("ground{}", x as usize),
        &|x| {
            let g: Vec<Value> = (0..x as usize)
                .map(|u| json!({"uav": u, "slot": half}))
                .collect();
            json!({"env": {"faults": {"grounded": g}}})
        },
        false,
        s,
    );
    p.figure(
        id,
        "Robustness: k of 10 UAVs grounded at slot 40",
        "(paper, unmeasured) robust to UAVs being grounded",
        Draw::Sweep {
            x_label: "UAVs grounded mid-episode k",
            metrics: vec![PROCESSED, COLLISIONS],
            series,
        },
    )
}

/// Robustness: each link dropped with probability p per slot.
fn fig_robust_links(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let robust = [AlgoName::GatEpsPpo, AlgoName::Maddpg, AlgoName::Ippo];
    let xs: Vec<f64> = (0..=5).map(|i| i as f64 / 10.0).collect();
    let series = sweep(
        &mut p,
        &robust,
        &xs,
        &|x| format!("drop{}", fmt_x((x * 10.0).round() / 10.0)),
        &|x| json!({"env": {"faults": {"link_drop_prob": (x * 10.0).round() / 10.0}}}),
        false,
        s,
    );
    p.figure(
        id,
        "Robustness: each link dropped with probability p per slot",
        "(paper, unmeasured) robust to failures",
        Draw::Sweep {
            x_label: "link drop probability p",
            metrics: vec![PROCESSED, COLLISIONS],
            series,
        },
    )
}

/// Reward scale: normalized (default) vs the paper's units (SPEC §1).
fn fig_reward_scale(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let mut series = headline_runs(&mut p, &REWARD_SCALE_LEARNERS, s.seeds, s);
    for c in &mut series {
        c.label.push_str(" (normalized)");
    }
    for a in REWARD_SCALE_LEARNERS {
        series.push(CurveSeries {
            label: format!("{} (paper scale)", label(a)),
            runs: (0..s.seeds as u64)
                .map(|seed| {
                    p.train(
                        a,
                        "paper-scale",
                        json!({"env": {"reward": {"scale": "paper"}}}),
                        seed,
                        s,
                    )
                })
                .collect(),
        });
    }
    let refs = heuristic_refs(&mut p, json!({}), s.seeds, s);
    p.figure(
        id,
        "Reward scale: normalized (default) vs the paper's units",
        "(SPEC §1) in paper units one metre of flight outweighs ten tasks",
        Draw::Curves {
            metrics: vec![PROCESSED, COLLISIONS],
            series,
            refs,
            tests: Vec::new(),
        },
    )
}

/// The paper's literal setting vs our defaults, one change at a time.
fn fig_literal(id: &str, s: &Scale) -> Figure {
    let p = Points::default();
    let g = AlgoName::GatEpsPpo;
    let mut variants = vec![(
        "defaults (own credit, w 0.2/0.8, ego map)",
        g,
        "default",
        json!({}),
    )];
    variants.extend(literal_changes().map(|(l, _, t, ov)| (l, g, t, ov)));
    variants.push(("paper literal (all three)", g, "literal", literal_overlay()));
    variant_figure(
        p,
        id,
        "GAT-EPS-PPO: the paper's literal setting vs our defaults, one change at a time",
        "the paper's setting (team credit, w1=w2=0.5, absolute map) reaches ≈99 %",
        variants,
        s,
    )
}

/// Today's defaults with one ingredient removed at a time (docs/TUNING.md).
fn fig_ablation(id: &str, s: &Scale) -> Figure {
    let p = Points::default();
    let g = AlgoName::GatEpsPpo;
    let obs = |o: Value| json!({"env": {"obs": o}});
    let mut variants = vec![
        ("defaults", g, "default", json!({})),
        (
            "− gain (unvisited_gain 0)",
            g,
            "nogain",
            obs(json!({"unvisited_gain": 0.0})),
        ),
        (
            "− Voronoi target (nearest)",
            g,
            "nearest",
            obs(json!({"unvisited_target": "nearest"})),
        ),
        (
            "− navigation features",
            g,
            "nonav",
            obs(json!({"unvisited_direction": false})),
        ),
        (
            "− new-cell bonus",
            g,
            "nobonus",
            json!({"env": {"reward": {"new_cell_bonus": 0.0}}}),
        ),
        (
            "− reward scale 0.1",
            g,
            "rs1",
            json!({"algo": {"ppo": {"reward_scale": 1.0}}}),
        ),
        (
            "− LR annealing",
            g,
            "noanneal",
            json!({"algo": {"ppo": {"anneal_lr": false}}}),
        ),
        (
            "− norm move clip (box)",
            g,
            "boxclip",
            json!({"env": {"move_clip": "box"}}),
        ),
    ];
    variants.extend(literal_changes().map(|(_, l, t, ov)| (l, g, t, ov)));
    variants.push(("− GAT (EPS-PPO)", AlgoName::EpsPpo, "default", json!({})));
    variant_figure(
        p,
        id,
        "GAT-EPS-PPO: today's defaults with one ingredient removed at a time",
        "(issue 5, not the paper) every default ingredient earns its place",
        variants,
        s,
    )
}

/// Energy per task vs processed tasks over w1 (w2 = 1 − w1).
fn fig_tradeoff(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let w1s = [0.1, 0.2, 0.35, 0.5, 0.65, 0.8];
    let ov = |w: f64| json!({"env": {"reward": {"w1": w, "w2": ((1.0 - w) * 100.0f64).round() / 100.0}}});
    let tag = |w: f64| format!("w1-{}", fmt_x(w));
    let mut series = Vec::new();
    for a in [AlgoName::GatEpsPpo, AlgoName::Ippo] {
        series.push(trained_series(
            &mut p,
            a,
            &w1s,
            s.seeds,
            &|w| (tag(w), ov(w)),
            s,
        ));
    }
    for h in REFERENCES {
        // Heuristics ignore the reward: one point each (w1 = NaN marks "any").
        let keys = p.eval_heuristic(h, "default", json!({}), s.seeds, s);
        series.push(SweepSeries {
            label: h.to_string(),
            points: vec![(f64::NAN, keys)],
        });
    }
    p.figure(
        id,
        "Energy per task vs processed tasks over w1 (w2 = 1 − w1)",
        "(SPEC §1) the weights decide whether hovering or serving is optimal",
        Draw::Tradeoff { series },
    )
}
/// A series of `algo` trained at every x of `xs` with the `(tag, overlay)` of
/// `cell(x)`, `seeds` seeds each, every model evaluated on its seed's test episodes.
fn trained_series(
    p: &mut Points,
    algo: AlgoName,
    xs: &[f64],
    seeds: usize,
    cell: &dyn Fn(f64) -> (String, Value),
    s: &Scale,
) -> SweepSeries {
    let points = xs
        .iter()
        .map(|&x| {
            let (tag, ov) = cell(x);
            let keys = (0..seeds as u64)
                .map(|seed| {
                    let run = p.train(algo, &tag, ov.clone(), seed, s);
                    p.eval_trained(&run, "default", json!({}), s)
                })
                .collect();
            (x, keys)
        })
        .collect();
    SweepSeries {
        label: label(algo).to_string(),
        points,
    }
}

/// The navigation-features overlay of the GAT 2×2 at x = 0 (off) and 1 (on):
/// `(tag, overlay)`; "on" is the default (`env.obs.unvisited_direction`).
fn nav_cell(x: f64) -> (String, Value) {
    if x == 0.0 {
        (
            "nonav".to_string(),
            json!({"env": {"obs": {"unvisited_direction": false}}}),
        )
    } else {
        ("default".to_string(), json!({}))
    }
}

/// GAT on (GAT-EPS-PPO) and off (EPS-PPO) at every x of `xs` with the
/// `(tag, overlay)` of `cell(x)`, `s.headline_seeds` models each, then the
/// heuristics (default world) on the same seeds' test episodes at every x.
fn gat_on_off(
    p: &mut Points,
    xs: &[f64],
    cell: &dyn Fn(f64) -> (String, Value),
    s: &Scale,
) -> Vec<SweepSeries> {
    let mut series: Vec<SweepSeries> = [AlgoName::GatEpsPpo, AlgoName::EpsPpo]
        .into_iter()
        .map(|a| trained_series(p, a, xs, s.headline_seeds, cell, s))
        .collect();
    for h in REFERENCES {
        let keys = p.eval_heuristic(h, "default", json!({}), s.headline_seeds, s);
        series.push(SweepSeries {
            label: h.to_string(),
            points: xs.iter().map(|&x| (x, keys.clone())).collect(),
        });
    }
    series
}

/// The GAT question as a 2×2: GAT on (GAT-EPS-PPO) / off (EPS-PPO, `algo.eps.gat`
/// false) × navigation features off (x = 0) / on (x = 1), each cell
/// `s.headline_seeds` models evaluated on their seeds' test episodes, the
/// heuristics (default world) on the same seeds'. GAT on + nav on is the
/// headline GAT-EPS-PPO, GAT off + nav on the headline EPS-PPO, nav off the
/// ablation's `nonav` points: only GAT off + nav off is trained for it alone.
fn fig_gat_2x2(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let series = gat_on_off(&mut p, &[0.0, 1.0], &nav_cell, s);
    p.figure(
        id,
        "The GAT question: GAT on/off × navigation features on/off (GAT-EPS-PPO's learner)",
        "(paper) the GAT is the method's central component: GAT-based EPS-PPO coordinates the swarm",
        Draw::Sweep {
            x_label: "navigation features (0 = off, 1 = on: env.obs.unvisited_direction)",
            metrics: vec![PROCESSED, COLLISIONS],
            series,
        },
    )
}

/// Sensed-user slots of the `sensing` figure's non-default cell.
pub const SENSED_USERS: usize = 4;

/// The sensing overlay at x = R_sense (m): the default (no sensed users, SPEC)
/// at x ≤ R_cov = 25 m, else [`SENSED_USERS`] slots within x metres.
/// The default coverage radius R_cov (`env.r_cov_m`): a sensing radius at or under
/// it adds nothing to SPEC's observation.
fn default_r_cov_m() -> f64 {
    RunConfig::default().env.r_cov_m
}

fn sensing_cell(x: f64) -> (String, Value) {
    if x <= default_r_cov_m() {
        ("default".to_string(), json!({}))
    } else {
        (
            format!("sense{}", fmt_x(x)),
            json!({"env": {"obs": {"sensed_users": SENSED_USERS, "sensing_radius_m": x}}}),
        )
    }
}

/// Beyond the paper (docs/TUNING.md, session 13): users seen beyond R_cov.
/// GAT on / off × sensing radius 25 m (= R_cov: SPEC's observation, the
/// headline models) / 40 m (`env.obs.sensed_users` = 4, `sensing_radius_m` =
/// 40), `s.headline_seeds` models per cell, the heuristics (which do not read
/// the sensed slots) on the same seeds' test episodes.
fn fig_sensing(id: &str, s: &Scale) -> Figure {
    let mut p = Points::default();
    let series = gat_on_off(&mut p, &[default_r_cov_m(), 40.0], &sensing_cell, s);
    p.figure(
        id,
        "Beyond the paper: users sensed beyond R_cov (GAT on/off × sensing radius)",
        "(ours, docs/TUNING.md session 13) seeing users at 40 m lifts the learner past voronoi-greedy",
        Draw::Sweep {
            x_label: "sensing radius R_sense, m (25 = R_cov: SPEC's observation)",
            metrics: vec![PROCESSED, COLLISIONS],
            series,
        },
    )
}

/// Whether `overlay` resolves to exactly `algo`'s default config.
fn is_default_overlay(algo: AlgoName, overlay: &Value) -> bool {
    match (
        RunConfig::resolve(Some(overlay), Some(algo)),
        RunConfig::resolve(None, Some(algo)),
    ) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Unique training and evaluation points of several figures, in the
/// deterministic order `--shard` splits and the workers take: training points
/// figure by figure in `figs` order (a point listed by an earlier figure comes
/// with it), by key within a figure, so `--all` trains the headline figures'
/// models first; evaluation points by key.
pub fn points_of(figs: &[Figure]) -> (Vec<TrainSpec>, Vec<EvalSpec>) {
    let mut t: Vec<TrainSpec> = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    let mut e = BTreeMap::new();
    for f in figs {
        let mut own: Vec<&TrainSpec> = f.trains.iter().filter(|x| !seen.contains(&x.key)).collect();
        own.sort_by(|a, b| a.key.cmp(&b.key));
        own.dedup_by(|a, b| a.key == b.key);
        for x in own {
            seen.insert(x.key.clone());
            t.push(x.clone());
        }
        for x in &f.evals {
            e.insert(x.key.clone(), x.clone());
        }
    }
    (t, e.into_values().collect())
}

/// Seconds per training episode on one core at M = 10: medians of the points of
/// session 9's one `reproduce --all --jobs 2 --threads 1` (Intel Xeon, AVX-512, 2 vCPUs;
/// GAT-EPS-PPO 0.26 over 59 runs, IPPO 0.132, MAPPO 0.057, MADDPG 0.228; EPS-/PS-PPO
/// 0.178, session 8's `--fig ablation` on the same machine). The older machine of
/// sessions 4–7 took 0.59 / 0.163 / 0.124 / 0.532 (docs/REPRODUCTION.md "Wall time").
pub fn train_episode_s(a: AlgoName) -> f64 {
    match a {
        AlgoName::GatEpsPpo => 0.26,
        AlgoName::EpsPpo | AlgoName::PsPpo => 0.18,
        AlgoName::Ippo => 0.13,
        AlgoName::Mappo => 0.057,
        AlgoName::Maddpg => 0.23,
    }
}

/// Seconds per test episode on one core at M = 10 (deterministic policy): medians of
/// session 9's `--all` evaluation points after the checkpoint load (GAT-EPS-PPO 0.022
/// over 175, IPPO 0.012, MADDPG 0.003); EPS-/PS-PPO and MAPPO, which session 9
/// evaluated nowhere, as IPPO (no GAT).
pub fn eval_episode_s(a: AlgoName) -> f64 {
    match a {
        AlgoName::GatEpsPpo => 0.022,
        AlgoName::EpsPpo | AlgoName::PsPpo | AlgoName::Ippo | AlgoName::Mappo => 0.012,
        AlgoName::Maddpg => 0.003,
    }
}

/// Seconds to load a checkpoint before an evaluation (measured: 0.15–0.6 s).
pub const EVAL_LOAD_S: f64 = 0.5;
/// Seconds per test episode of a heuristic (measured: ≈1 ms).
pub const HEURISTIC_EPISODE_S: f64 = 0.002;

fn fleet(overlay: &Value) -> f64 {
    overlay
        .pointer("/env/num_uavs")
        .and_then(Value::as_f64)
        .unwrap_or(10.0)
}

/// Estimated one-core seconds of a training point (cost ∝ M · episodes).
pub fn estimate_train_s(t: &TrainSpec) -> f64 {
    train_episode_s(t.algo) * fleet(&t.overlay) / 10.0 * t.episodes as f64
}

/// Estimated one-core seconds of an evaluation point.
pub fn estimate_eval_s(e: &EvalSpec) -> f64 {
    let m = fleet(&e.overlay) / 10.0;
    match &e.player {
        PlayerSpec::Trained(k) => {
            let algo = k
                .split("__")
                .next()
                .and_then(|a| AlgoName::parse(a).ok())
                .unwrap_or(AlgoName::GatEpsPpo);
            EVAL_LOAD_S + eval_episode_s(algo) * m * e.episodes as f64
        }
        PlayerSpec::Heuristic(_) => HEURISTIC_EPISODE_S * m * e.episodes as f64,
    }
}
