//! The claims checker (`report::claims`, `uavmec claims`): every number of
//! `docs/claims.json` is recomputed from the committed `scores.csv` files and
//! must equal the number written in its document, rounded as written. The
//! checker itself is tested on quick figures made here: numbers computed
//! independently from the point files pass, a wrong one fails.

use serde_json::Value;
use std::fs;
use std::path::Path;
use uavmec::report::claims::{check_claims, Claim, ClaimsFile};
use uavmec::report::stats::{mean, normalized_score};

mod common;
use common::{reproduce_tiny, s, scratch, uavmec};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_committed_claim_is_recomputed_from_committed_scores() {
    let text = fs::read_to_string(repo().join("docs/claims.json")).unwrap();
    let file: ClaimsFile = serde_json::from_str(&text).unwrap();
    assert_eq!(file.root, "results/full");
    let bad: Vec<String> = check_claims(repo(), &file)
        .into_iter()
        .filter(|c| !c.ok)
        .map(|c| {
            format!(
                "{:?}: written {}, computed {:?}",
                c.claim.text, c.claim.value, c.computed
            )
        })
        .collect();
    assert!(
        bad.is_empty(),
        "claims that do not hold:\n{}",
        bad.join("\n")
    );
}

fn point_mean(out: &Path, key: &str) -> f64 {
    let p = out.join(format!("points/eval/{key}.json"));
    let v: Value = serde_json::from_slice(&fs::read(&p).unwrap()).unwrap();
    v["mean"]["processed_pct"].as_f64().unwrap()
}

#[test]
fn the_checker_recomputes_quick_figures_and_catches_a_wrong_number() {
    let out = scratch("claims", "quick");
    reproduce_tiny("7", &out);
    // Independently, from the point files: GAT-EPS-PPO's test mean, its
    // paired difference to greedy, and the normalised score.
    let seeds = [0u64, 10000];
    let gat: Vec<f64> = seeds
        .iter()
        .map(|s| {
            point_mean(
                &out,
                &format!("gat-eps-ppo__default__s{s}__e1__default__k1"),
            )
        })
        .collect();
    let h = |name: &str| -> Vec<f64> {
        seeds
            .iter()
            .map(|s| point_mean(&out, &format!("{name}__s{s}__default__k1")))
            .collect()
    };
    let (greedy, oracle) = (h("greedy"), h("oracle"));
    let diff = mean(&[gat[0] - greedy[0], gat[1] - greedy[1]]);
    let norm = normalized_score(mean(&gat), mean(&greedy), mean(&oracle));
    let claim = |statistic: &str, v: f64, decimals: usize| {
        let value = format!("{v:.decimals$}");
        Claim {
            doc: "doc.md".into(),
            text: format!("{statistic} is {value} here"),
            figure: "7".into(),
            series: "GAT-EPS-PPO (test)".into(),
            x: None,
            metric: "processed_pct".into(),
            statistic: statistic.into(),
            decimals,
            value,
        }
    };
    let claims = vec![
        claim("mean", mean(&gat), 2),
        claim("paired_mean:greedy", diff, 3),
        claim("normalized", norm, 2),
        claim("n", 2.0, 0),
    ];
    let doc: String = claims.iter().map(|c| format!("{}\n", c.text)).collect();
    fs::write(out.join("doc.md"), &doc).unwrap();
    let file = ClaimsFile {
        root: ".".into(),
        claims,
    };
    let checks = check_claims(&out, &file);
    for c in &checks {
        assert!(c.ok, "{:?} computed {:?}", c.claim, c.computed);
    }
    // A number off by one unit of its last decimal fails, and so does a claim
    // whose text is not in its document.
    let mut wrong = file.clone();
    let v: f64 = wrong.claims[0].value.parse().unwrap();
    let bumped = format!("{:.2}", v + 0.01);
    wrong.claims[0].text = wrong.claims[0]
        .text
        .replace(&wrong.claims[0].value, &bumped);
    wrong.claims[0].value = bumped;
    fs::write(
        out.join("doc.md"),
        doc.replace(&file.claims[0].text, &wrong.claims[0].text),
    )
    .unwrap();
    let checks = check_claims(&out, &wrong);
    assert!(!checks[0].ok, "a wrong number passed: {:?}", checks[0]);
    assert!(checks[1..].iter().all(|c| c.ok));
    fs::write(out.join("doc.md"), "").unwrap();
    assert!(
        check_claims(&out, &file).iter().all(|c| !c.ok),
        "text not in its doc"
    );
    // The command: exit 0 when every claim holds, 1 otherwise.
    fs::write(out.join("doc.md"), &doc).unwrap();
    let cf = out.join("claims.json");
    fs::write(&cf, serde_json::to_string(&file).unwrap()).unwrap();
    let (c, so, se) = uavmec(&["claims", "--file", s(&cf), "--repo", s(&out)]);
    assert_eq!(c, 0, "{so}\n{se}");
    assert!(so.contains("4 of 4 claims hold"), "{so}");
    fs::write(&cf, serde_json::to_string(&wrong).unwrap()).unwrap();
    let (c, so, _) = uavmec(&["claims", "--file", s(&cf), "--repo", s(&out)]);
    assert_eq!(c, 1, "{so}");
    let _ = fs::remove_dir_all(&out);
}
