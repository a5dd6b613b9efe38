//! Run directories, CSV round trips, statistics and SVG well-formedness.

use ndarray::Array2;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::fs;
use std::path::PathBuf;
use uavmec::report::csv::{format_f64, truncate_rows, CsvRecord, CsvTable, CsvWriter};
use uavmec::report::files::{
    atomic_write, create_run_dir, git_revision, require_run_dir, Manifest,
};
use uavmec::report::stats::*;
use uavmec::report::svg::*;

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("report_files_{name}"));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

uavmec::csv_record! {
    /// A metrics-like row.
    #[derive(Clone, Debug, PartialEq)]
    struct Row {
        episode: usize,
        sum_reward: f64,
        processed_pct: f32,
        policy: String,
    }
}

// ---------------------------------------------------------------- csv

#[test]
fn floats_round_trip_bit_exactly() {
    let mut rng = SmallRng::seed_from_u64(1);
    let mut s = String::new();
    let mut check = |v: f64| {
        s.clear();
        format_f64(v, &mut s);
        let back: f64 = s.parse().unwrap();
        assert!(
            back.to_bits() == v.to_bits() || (v.is_nan() && back.is_nan()),
            "{v:e} -> {s}"
        );
        assert!(!s.contains(' '));
    };
    for _ in 0..20_000 {
        let v = f64::from_bits(rng.random::<u64>());
        check(v);
    }
    for v in [
        0.0,
        -0.0,
        1.0,
        -1.5,
        0.1,
        1e-20,
        1e-5,
        9.99e-6,
        1e16,
        123456789.125,
        f64::MAX,
        f64::MIN_POSITIVE,
        5e-324,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
    ] {
        check(v);
    }
    let mut t = String::new();
    format_f64(0.1, &mut t);
    format_f64(1e-20, &mut t);
    assert_eq!(t, "0.11e-20");
}

#[test]
fn writer_reader_round_trip_and_byte_identical() {
    let d = tmp("csv_rt");
    let rows: Vec<Row> = (0..5)
        .map(|e| Row {
            episode: e,
            sum_reward: -1.0 / (e as f64 + 3.0),
            processed_pct: 0.1 * e as f32,
            policy: if e == 2 {
                "a,\"b\"".into()
            } else {
                "ppo".into()
            },
        })
        .collect();
    let write = |p: &PathBuf| {
        let mut w = CsvWriter::create(p, Row::FIELDS).unwrap();
        for r in &rows {
            w.write_record(r).unwrap();
        }
    };
    let (a, b) = (d.join("a.csv"), d.join("b.csv"));
    write(&a);
    write(&b);
    let bytes = fs::read(&a).unwrap();
    assert_eq!(bytes, fs::read(&b).unwrap());
    let text = String::from_utf8(bytes).unwrap();
    assert!(text.starts_with("episode,sum_reward,processed_pct,policy\n"));
    assert!(text.contains("\"a,\"\"b\"\"\""));
    let t = CsvTable::read(&a).unwrap();
    assert_eq!(t.header, Row::FIELDS);
    assert_eq!(t.rows.len(), 5);
    let rew = t.column_f64("sum_reward").unwrap();
    for (r, v) in rows.iter().zip(&rew) {
        assert_eq!(r.sum_reward.to_bits(), v.to_bits());
    }
    let pct = t.column_f64("processed_pct").unwrap();
    for (r, v) in rows.iter().zip(&pct) {
        assert_eq!(r.processed_pct, *v as f32);
    }
    assert_eq!(t.rows[2][3], "a,\"b\"");
    assert!(t.column_f64("policy").is_err());
    assert!(t.column_f64("nope").is_err());
    // Rewriting the parsed table gives the same bytes.
    assert_eq!(t.to_csv_string(), text);
}

#[test]
fn append_checks_header_and_repairs_torn_line() {
    let d = tmp("csv_append");
    let p = d.join("m.csv");
    let h = ["episode", "x"];
    {
        let mut w = CsvWriter::append(&p, &h).unwrap(); // creates with header
        w.write_fields(&[&0usize, &1.5f64]).unwrap();
        assert!(w.write_fields(&[&1usize]).is_err());
    }
    // Simulate a crash mid-row.
    let mut text = fs::read_to_string(&p).unwrap();
    text.push_str("1,2.");
    fs::write(&p, &text).unwrap();
    {
        let mut w = CsvWriter::append(&p, &h).unwrap();
        w.write_fields(&[&1usize, &2.25f64]).unwrap();
    }
    assert_eq!(
        fs::read_to_string(&p).unwrap(),
        "episode,x\n0,1.5\n1,2.25\n"
    );
    let err = CsvWriter::append(&p, &["episode", "y"]).err().unwrap();
    assert!(err.to_string().contains("header"));
    // Resume from a checkpoint at episode 1: keep one row.
    truncate_rows(&p, 1).unwrap();
    assert_eq!(fs::read_to_string(&p).unwrap(), "episode,x\n0,1.5\n");
    assert!(truncate_rows(&p, 5).is_err());
}

#[test]
fn merge_shards_and_reject_bad_files() {
    let mut a = CsvTable::parse("s,v\n0,1\n").unwrap();
    let b = CsvTable::parse("s,v\r\n1,2\r\n").unwrap();
    a.extend(b).unwrap();
    assert_eq!(a.rows, vec![vec!["0", "1"], vec!["1", "2"]]);
    assert!(a.extend(CsvTable::parse("s,w\n").unwrap()).is_err());
    assert!(CsvTable::parse("a,b\n1\n").is_err());
    assert!(CsvTable::parse("a\n\"open\n").is_err());
    assert!(CsvTable::parse("").is_err());
    let t = CsvTable::parse("a,b\n\"x\ny\",\n").unwrap();
    assert_eq!(t.rows, vec![vec!["x\ny", ""]]);
}

// ---------------------------------------------------------------- files

#[test]
fn atomic_write_replaces_and_leaves_no_temp() {
    let d = tmp("atomic");
    let p = d.join("f.txt");
    atomic_write(&p, b"one").unwrap();
    atomic_write(&p, b"two").unwrap();
    assert_eq!(fs::read(&p).unwrap(), b"two");
    let names: Vec<_> = fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn run_dir_refuses_overwrite_without_force() {
    let d = tmp("rundir");
    let run = d.join("runs/a");
    create_run_dir(&run, false).unwrap(); // new, with parents
    create_run_dir(&run, false).unwrap(); // empty is fine
    fs::write(run.join("metrics.csv"), "x\n").unwrap();
    let err = create_run_dir(&run, false).unwrap_err();
    assert!(err.to_string().contains("--force"), "{err}");
    // Not a run dir (no manifest): refused even with force, nothing deleted.
    assert!(create_run_dir(&run, true).is_err());
    assert!(run.join("metrics.csv").exists());
    assert!(require_run_dir(&run).is_err());
    let m = Manifest::new(serde_json::json!({"env": {"num_uavs": 10}}), 42, 2);
    m.write(&run).unwrap();
    require_run_dir(&run).unwrap();
    assert_eq!(Manifest::read(&run).unwrap(), m);
    create_run_dir(&run, true).unwrap();
    assert_eq!(fs::read_dir(&run).unwrap().count(), 0);
}

#[test]
fn manifest_fields() {
    let m = Manifest::new(serde_json::json!({"a": 1}), 7, 3);
    assert_eq!(m.crate_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(m.seed, 7);
    assert_eq!(m.threads, 3);
    assert!(!m.command_line.is_empty());
    assert!(m.start_time.ends_with('Z') && m.start_time.len() == 20);
    let rev = git_revision();
    let hex = rev.trim_end_matches("-dirty");
    assert!(
        rev == "unknown" || (hex.len() == 40 && hex.chars().all(|c| c.is_ascii_hexdigit())),
        "{rev}"
    );
    let v: serde_json::Value = serde_json::to_value(&m).unwrap();
    for k in [
        "config",
        "seed",
        "crate_version",
        "git_revision",
        "threads",
        "command_line",
        "start_time",
    ] {
        assert!(v.get(k).is_some(), "{k}");
    }
}

// ---------------------------------------------------------------- stats

#[test]
fn basic_statistics_on_known_inputs() {
    assert_eq!(mean(&[1.0, 2.0, 3.0, 4.0]), 2.5);
    assert!(
        (std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]) - (32.0f64 / 7.0).sqrt()).abs() < 1e-15
    );
    assert_eq!(std(&[3.0]), 0.0);
    assert!(mean(&[]).is_nan());
    assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), 2.5);
    assert_eq!(percentile_sorted(&[0.0, 10.0], 25.0), 2.5);
    // IQM: n = 8 drops 2 from each end.
    assert_eq!(iqm(&[8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]), 4.5);
    // Robust to outliers where the mean is not.
    assert_eq!(iqm(&[-1000.0, 1.0, 2.0, 3.0, 1000.0, 2.0, 2.0, 1.0]), 1.75);
    // n = 5 drops 1 from each end (scipy trim_mean(x, 0.25)).
    assert_eq!(iqm(&[0.0, 1.0, 2.0, 3.0, 100.0]), 2.0);
    assert_eq!(
        moving_average(&[1.0, 2.0, 3.0, 4.0], 2),
        vec![1.0, 1.5, 2.5, 3.5]
    );
    let (m, s) = mean_std_across(&[vec![1.0, 2.0, 3.0], vec![3.0, 4.0]]);
    assert_eq!(m, vec![2.0, 3.0]);
    assert_eq!(s, vec![2f64.sqrt(), 2f64.sqrt()]);
}

#[test]
fn bootstrap_is_deterministic_and_stratified() {
    let mut rng = SmallRng::seed_from_u64(3);
    let scores: Vec<Vec<f64>> = (0..3)
        .map(|t| {
            (0..10)
                .map(|_| t as f64 + rng.random_range(0.0..1.0))
                .collect()
        })
        .collect();
    let a = stratified_bootstrap_ci(&scores, iqm_in_place, 2000, 0.95, 9);
    let b = stratified_bootstrap_ci(&scores, iqm_in_place, 2000, 0.95, 9);
    assert_eq!(a, b);
    assert!(a.lo < a.point && a.point < a.hi);
    assert_eq!(a.point, iqm(&scores.concat()));
    // Constant scores: a degenerate interval.
    let c = stratified_bootstrap_ci(&[vec![2.0; 5]], |x| mean(x), 500, 0.95, 1);
    assert_eq!((c.lo, c.point, c.hi), (2.0, 2.0, 2.0));
    // Stratification: task A all 0, task B all 1, equal runs -> every
    // replicate's mean is exactly 0.5 (an unstratified resample would vary).
    let s = stratified_bootstrap_ci(&[vec![0.0; 6], vec![1.0; 6]], |x| mean(x), 500, 0.95, 2);
    assert_eq!((s.lo, s.hi), (0.5, 0.5));
}

#[test]
fn bootstrap_width_matches_normal_theory() {
    // 400 N(0,1)-like draws (sum of 12 uniforms - 6): the 95 % CI of the mean
    // should be about ±1.96/sqrt(400) = ±0.098.
    let mut rng = SmallRng::seed_from_u64(4);
    let xs: Vec<f64> = (0..400)
        .map(|_| (0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0)
        .collect();
    let sd = std(&xs);
    let ci = stratified_bootstrap_ci(&[xs], |x| mean(x), 4000, 0.95, 5);
    let half = (ci.hi - ci.lo) / 2.0;
    let want = 1.96 * sd / 20.0;
    assert!(
        (half / want - 1.0).abs() < 0.1,
        "half-width {half} vs {want}"
    );
}

// ---------------------------------------------------------------- svg

/// Tags balanced, entities valid, attribute quotes paired, no NaN/inf.
fn assert_well_formed(svg: &str) {
    assert!(svg.starts_with("<?xml"));
    assert!(
        !svg.contains("NaN") && !svg.contains("inf\"") && !svg.contains("inf,"),
        "non-finite number"
    );
    let mut stack: Vec<String> = Vec::new();
    let mut rest = svg;
    while let Some(i) = rest.find('<') {
        check_text(&rest[..i]);
        let j = rest[i..].find('>').expect("unclosed tag") + i;
        let tag = &rest[i + 1..j];
        assert!(!tag.contains('<'), "`<` inside tag {tag}");
        assert_eq!(tag.matches('"').count() % 2, 0, "odd quotes in {tag}");
        check_text(tag);
        if tag.starts_with('?') {
        } else if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else if !tag.ends_with('/') {
            stack.push(tag.split_whitespace().next().unwrap().to_string());
        }
        rest = &rest[j + 1..];
    }
    check_text(rest);
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    // Every number in a coordinate attribute parses as finite.
    for attr in [
        " x=\"",
        " y=\"",
        " x1=\"",
        " y2=\"",
        " cx=\"",
        " cy=\"",
        " r=\"",
        " points=\"",
        " width=\"",
        " height=\"",
    ] {
        for part in svg.split(attr).skip(1) {
            let val = &part[..part.find('"').unwrap()];
            for num in val
                .split([' ', ','])
                .filter(|s| !s.is_empty() && !s.ends_with('%'))
            {
                let v: f64 = num.parse().unwrap_or_else(|_| panic!("bad number `{num}`"));
                assert!(v.is_finite());
            }
        }
    }
}

fn check_text(t: &str) {
    assert!(!t.contains('>'), "raw `>` in `{t}`");
    for (i, _) in t.match_indices('&') {
        let e = &t[i..];
        assert!(
            ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                .iter()
                .any(|x| e.starts_with(x)),
            "bad entity in `{t}`"
        );
    }
}

#[test]
fn line_chart_is_well_formed_and_skips_non_finite() {
    let x: Vec<f64> = (0..100).map(|i| i as f64).collect();
    let y1: Vec<f64> = x.iter().map(|v| (v / 10.0).sin()).collect();
    let mut y2: Vec<f64> = x.iter().map(|v| v / 100.0).collect();
    y2[10] = f64::NAN;
    y2[50] = f64::INFINITY;
    let spread = vec![0.1; 100];
    let chart = Chart::new("Sum reward <GAT> & co", "episode", "reward")
        .with_series(Series::new("GAT-EPS-PPO", x.clone(), y1).with_spread(&spread))
        .with_series(Series::new("MADDPG \"b\"", x, y2));
    let svg = render_line_chart(&chart);
    assert_well_formed(&svg);
    assert!(svg.contains("GAT-EPS-PPO"));
    assert!(svg.contains("MADDPG &quot;b&quot;"));
    assert!(svg.contains("Sum reward &lt;GAT&gt; &amp; co"));
    assert_eq!(svg.matches("<polygon").count(), 1);
    // Series 2 is broken in three pieces by the two bad points.
    assert_eq!(svg.matches("<polyline").count(), 1 + 3);
    let d = tmp("svg");
    line_chart(&d.join("fig.svg"), &chart).unwrap();
    assert_eq!(fs::read_to_string(d.join("fig.svg")).unwrap(), svg);
    // Degenerate inputs still give a valid file.
    assert_well_formed(&render_line_chart(&Chart::new("empty", "x", "y")));
    let flat =
        Chart::new("flat", "x", "y").with_series(Series::new("c", vec![0.0, 1.0], vec![3.0, 3.0]));
    assert_well_formed(&render_line_chart(&flat));
    let one = Chart::new("one", "x", "y").with_series(Series::new(
        "p",
        vec![f64::NAN, 2.0],
        vec![1.0, 1.0],
    ));
    assert_well_formed(&render_line_chart(&one));
}

#[test]
fn axis_ticks_are_nice() {
    let a = Axis::nice(0.3, 97.0);
    assert_eq!(a.lo, 0.0);
    assert_eq!(a.hi, 100.0);
    assert_eq!(a.ticks, vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
    assert_eq!(a.label(40.0), "40");
    let b = Axis::fixed(0.0, 1.0);
    assert_eq!(b.label(0.2), "0.2");
    assert!(b.ticks.iter().all(|&t| (0.0..=1.0).contains(&t)));
    let c = Axis::nice(-0.013, 0.011);
    assert!(c.lo <= -0.013 && c.hi >= 0.011 && c.ticks.len() >= 3);
}

#[test]
fn scatter_and_heat_map_are_well_formed() {
    let mut sc = ScatterChart::new("Start positions & trajectories", "x (m)", "y (m)");
    sc.x_range = Some((0.0, 250.0));
    sc.y_range = Some((0.0, 250.0));
    for m in 0..3 {
        let pts: Vec<[f64; 2]> = (0..20)
            .map(|t| [20.0 + 10.0 * t as f64, 40.0 * m as f64 + t as f64])
            .collect();
        let colour = Some(uavmec::report::style::FALLBACK[m].to_string());
        sc.points.push(PointSet {
            name: format!("UAV {m} start"),
            points: vec![pts[0]],
            radius: Some(25.0),
            colour: colour.clone(),
            labels: vec![format!("start {m}")],
        });
        sc.lines.push(Polyline {
            name: String::new(),
            points: pts,
            colour,
        });
    }
    sc.points.push(PointSet {
        name: "users".into(),
        points: vec![[1.0, f64::NAN], [5.0, 5.0]],
        radius: None,
        colour: None,
        labels: Vec::new(),
    });
    let svg = render_scatter_chart(&sc);
    assert_well_formed(&svg);
    assert!(svg.contains("UAV 2 start") && svg.contains("users") && svg.contains(">start 2<"));
    assert_eq!(svg.matches("<polyline").count(), 3);

    let mut v = Array2::from_shape_fn((16, 16), |(r, c)| (r * 16 + c) as f64);
    v[[3, 3]] = f64::NAN;
    let mut hm = HeatMap::new("Coverage", v, (0.0, 250.0), (0.0, 250.0));
    hm.value_label = "visits".into();
    let svg = render_heat_map(&hm);
    assert_well_formed(&svg);
    assert!(svg.contains("#cccccc") && svg.contains("visits"));
    assert!(svg.contains(&colour_scale(0.0)) && svg.contains(&colour_scale(1.0)));
    assert_ne!(colour_scale(0.0), colour_scale(1.0));
    let d = tmp("heat");
    heat_map(&d.join("h.svg"), &hm).unwrap();
    scatter_chart(&d.join("s.svg"), &sc).unwrap();
    assert!(d.join("h.svg").exists() && d.join("s.svg").exists());
}
