//! Traces of trained policies (`eval --trace`), `--episode-seed` replays, and
//! `uavmec replay`: the page written, bad traces refused naming the line.

use std::fs;
use std::path::{Path, PathBuf};

mod common;
use common::{s, uavmec};

fn scratch(name: &str) -> PathBuf {
    common::scratch("replay", name)
}

fn lines(p: &Path) -> Vec<serde_json::Value> {
    fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The lines of episode `k` of a trace, without the episode index (so that the same
/// episode traced as episode 0 of another trace compares equal).
fn episode(ls: &[serde_json::Value], k: u64) -> Vec<serde_json::Value> {
    ls.iter()
        .filter(|l| l["episode"] == k)
        .map(|l| {
            let mut l = l.clone();
            l.as_object_mut().unwrap().remove("episode");
            l
        })
        .collect()
}

const TINY: &str = r#"{"env": {"num_uavs": 3, "num_users": 8, "num_slots": 8, "area_m": 120},
    "algo": {"eps": {"net": {"conv1": 2, "conv2": 2, "cnn_out": 6, "mlp": 6,
        "gat_heads": 2, "gat_width": 6, "hidden": 6}}},
    "train": {"threads": 1}}"#;

#[test]
fn eval_traces_every_learner_and_episode_seed_replays() {
    let dir = scratch("eval");
    let cfg = dir.join("tiny.json");
    fs::write(&cfg, TINY).unwrap();
    for algo in ["gat-eps-ppo", "mappo", "maddpg"] {
        let run = dir.join(algo);
        let (c, o, e) = uavmec(&[
            "train",
            "--algo",
            algo,
            "--config",
            s(&cfg),
            "--episodes",
            "2",
            "--quiet",
            "--out",
            s(&run),
        ]);
        assert_eq!(c, 0, "{o}{e}");
        for stochastic in [false, true] {
            // eval of `run` with `extra` flags, traced to `tr`: its lines.
            let eval = |extra: &[&str], tr: &Path| {
                let mut args = vec!["eval", "--checkpoint", s(&run), "--trace", s(tr)];
                args.extend_from_slice(extra);
                if stochastic {
                    args.push("--stochastic");
                }
                let (c, o, e) = uavmec(&args);
                assert_eq!(c, 0, "{o}{e}");
                lines(tr)
            };
            let ls = eval(
                &["--episodes", "3"],
                &dir.join(format!("{algo}-{stochastic}.jsonl")),
            );
            let h = &ls[0];
            assert_eq!(h["schema"], 2);
            assert_eq!(h["source"]["kind"], "checkpoint");
            assert_eq!(h["source"]["policy"], algo);
            assert_eq!(h["source"]["checkpoint"], s(&run));
            assert_eq!(h["source"]["deterministic"], !stochastic);
            assert_eq!(h["episodes"], 3);
            assert!(h["base_seed"].is_string());
            let slots = ls.iter().filter(|l| l["kind"] == "slot").count();
            assert!(slots >= 3, "{slots} slot lines");
            let seed = h["episode_seeds"][1].as_str().unwrap().to_string();
            assert_eq!(ls.iter().filter(|l| l["kind"] == "summary").count(), 3);
            // Episode 1, replayed alone from its seed, is the same episode line for line.
            let l1 = eval(
                &["--episode-seed", &seed],
                &dir.join(format!("{algo}-{stochastic}-one.jsonl")),
            );
            assert!(l1[0]["base_seed"].is_null());
            assert_eq!(l1[0]["episode_seeds"][0], seed.as_str());
            assert_eq!(episode(&l1, 0), episode(&ls, 1), "{algo}");
            assert_ne!(episode(&ls, 0), episode(&ls, 1));
        }
    }
    // simulate: the same rule. `sim(extra, tr)`: the random policy traced to `tr`.
    let sim = |extra: &[&str], tr: &Path| {
        let mut args = vec!["simulate", "--policy", "random", "--config", s(&cfg)];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--trace", s(tr)]);
        let (c, _, e) = uavmec(&args);
        assert_eq!(c, 0, "{e}");
        lines(tr)
    };
    let ls = sim(&["--episodes", "3", "--seed", "7"], &dir.join("sim.jsonl"));
    let seed = ls[0]["episode_seeds"][2].as_str().unwrap().to_string();
    let one = sim(&["--episode-seed", &seed], &dir.join("sim-one.jsonl"));
    assert_eq!(episode(&one, 0), episode(&ls, 2));
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn outputs_are_refused_unless_force_and_parents_are_created() {
    let dir = scratch("force");
    let tr = dir.join("a/b/t.jsonl");
    let sim = |extra: &[&str]| {
        let mut a = vec!["simulate", "--policy", "hover", "--trace", s(&tr)];
        a.extend_from_slice(extra);
        uavmec(&a)
    };
    assert_eq!(sim(&[]).0, 0, "parents created");
    let before = fs::read(&tr).unwrap();
    let (c, out, e) = sim(&["--seed", "3"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--force") && e.contains("t.jsonl"), "{e}");
    assert!(out.is_empty(), "refused before any work: {out}");
    assert_eq!(fs::read(&tr).unwrap(), before, "nothing overwritten");
    assert_eq!(sim(&["--seed", "3", "--force"]).0, 0);
    assert_ne!(fs::read(&tr).unwrap(), before);
    let (c, _, e) = uavmec(&[
        "eval",
        "--policy",
        "hover",
        "--episodes",
        "1",
        "--trace",
        s(&tr),
    ]);
    assert_eq!(c, 2, "{e}");
    let page = dir.join("p/replay.html");
    assert_eq!(uavmec(&["replay", s(&tr), "--out", s(&page)]).0, 0);
    let (c, _, e) = uavmec(&["replay", s(&tr), "--out", s(&page)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--force"), "{e}");
    assert_eq!(
        uavmec(&["replay", s(&tr), "--out", s(&page), "--force"]).0,
        0
    );
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn replay_writes_one_self_contained_page() {
    let dir = scratch("page");
    let (a, b) = (dir.join("greedy.jsonl"), dir.join("hover.jsonl"));
    for (p, t) in [("greedy", &a), ("hover", &b)] {
        let (c, _, e) = uavmec(&[
            "simulate",
            "--policy",
            p,
            "--episodes",
            "2",
            "--seed",
            "4",
            "--trace",
            s(t),
        ]);
        assert_eq!(c, 0, "{e}");
    }
    let page = dir.join("r.html");
    let (c, out, e) = uavmec(&["replay", s(&a), s(&b), "--labels", "G,H", "--out", s(&page)]);
    assert_eq!(c, 0, "{e}");
    assert!(out.contains("2 / 2 episodes"), "{out}");
    let html = fs::read_to_string(&page).unwrap();
    // No network: nothing is fetched from anywhere.
    for bad in [
        "http://", "https://", "src=\"", "<link", "@import", "fetch(",
    ] {
        assert!(!html.contains(bad), "the page refers to `{bad}`");
    }
    let start = html
        .find("<script id=\"data\" type=\"application/json\">")
        .unwrap();
    let body = &html[start..];
    let json = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
    let data: serde_json::Value = serde_json::from_str(json).unwrap();
    assert_eq!(data.as_array().unwrap().len(), 2);
    assert_eq!(data[0]["label"], "G");
    assert_eq!(data[1]["source"]["policy"], "hover");
    let ep = &data[0]["episodes"][1];
    let t = ep["slots"].as_u64().unwrap() as usize;
    assert_eq!(ep["ux"].as_array().unwrap().len(), (t + 1) * 10);
    assert_eq!(ep["nb"].as_array().unwrap().len(), t * 10);
    // The page's data agree with the trace: processed per slot, the seed as a string.
    let ls = lines(&a);
    let proc: Vec<u64> = ls
        .iter()
        .filter(|l| l["kind"] == "slot" && l["episode"] == 1)
        .map(|l| l["processed"].as_u64().unwrap())
        .collect();
    let page_proc: Vec<u64> = ep["proc"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(page_proc, proc);
    assert_eq!(ep["seed"], ls[0]["episode_seeds"][1]);
    fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_traces_are_refused_naming_the_line() {
    let dir = scratch("bad");
    let good = dir.join("good.jsonl");
    let (c, _, e) = uavmec(&[
        "simulate",
        "--policy",
        "greedy",
        "--episodes",
        "2",
        "--trace",
        s(&good),
    ]);
    assert_eq!(c, 0, "{e}");
    let text = fs::read_to_string(&good).unwrap();
    let n = text.lines().count();
    let check = |name: &str, body: &str, want: &[&str]| {
        let p = dir.join(name);
        fs::write(&p, body).unwrap();
        let out = dir.join(format!("{name}.html"));
        let (c, _, e) = uavmec(&["replay", s(&p), "--out", s(&out)]);
        assert_eq!(c, 2, "{name}: {e}");
        for w in want {
            assert!(e.contains(w), "{name}: `{w}` not in {e}");
        }
        assert!(!out.exists(), "{name}: no page written");
    };
    check("empty.jsonl", "", &["empty.jsonl", "empty file"]);
    // Cut in the middle of a line, and after a whole line inside episode 1.
    let cut = &text[..text.len() - 100];
    check(
        "cut.jsonl",
        cut,
        &[&format!("line {n}:"), "not JSON", "truncated"],
    );
    let whole: Vec<&str> = text.lines().collect();
    let part = whole[..n - 3].join("\n");
    check(
        "part.jsonl",
        &part,
        &[&format!("line {}:", n - 3), "episode 1", "truncated"],
    );
    let old = text.replacen("\"schema\":2,", "", 1);
    check("old.jsonl", &old, &["line 1:", "schema"]);
    let v9 = text.replacen("\"schema\":2,", "\"schema\":9,", 1);
    check("v9.jsonl", &v9, &["line 1:", "schema 9", "reads schema 2"]);
    let no_header = whole[1..].join("\n");
    check("nohead.jsonl", &no_header, &["line 1:", "header"]);
    let two_episodes = whole
        .iter()
        .filter(|l| l.contains("\"kind\":\"summary\""))
        .count();
    assert_eq!(two_episodes, 2);
    // A field missing in a slot line names it.
    let bad_field = text.replacen("\"x\":", "\"X\":", 1);
    check("field.jsonl", &bad_field, &["line 3:", "uavs[0].x"]);
    fs::remove_dir_all(&dir).ok();
}
