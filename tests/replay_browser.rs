//! The replay page in a real browser: headless Chromium (Debian's `chromium`) opens the
//! page made from the committed trace `tests/data/replay_small.jsonl` at a chosen episode
//! and slot; the screenshot must show each checked UAV's disc at the position the trace
//! gives for that slot (and not at its slot-0 position), and the panel's processed % must
//! be the trace's. Under `CI=true` a missing Chromium fails the test; elsewhere it skips.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

const TRACE: &str = "tests/data/replay_small.jsonl";
const WINDOW: (u32, u32) = (1200, 900);

/// Chromium on PATH (or `$UAVMEC_CHROMIUM`).
fn chromium() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("UAVMEC_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// Runs Chromium headless on `url` with a fresh profile and no network use.
fn browse(bin: &Path, dir: &Path, url: &str, extra: &[String]) -> String {
    let profile = dir.join(format!("profile-{}", extra.len()));
    let o = Command::new(bin)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--force-device-scale-factor=1",
            "--hide-scrollbars",
            "--virtual-time-budget=3000",
            &format!("--window-size={},{}", WINDOW.0, WINDOW.1),
            &format!("--user-data-dir={}", profile.display()),
        ])
        .args(extra)
        .arg(url)
        .output()
        .expect("run chromium");
    assert!(
        o.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The page's UAV colour: hue 360·m/M, saturation 0.85, lightness 0.42 (as `uavColour`).
fn uav_colour(m: usize, n: usize) -> [f64; 3] {
    let h = (m as f64 * 360.0 / n as f64).round();
    let (s, l) = (0.85, 0.42);
    let a = s * f64::min(l, 1.0 - l);
    let f = |k0: f64| {
        let k = (k0 + h / 30.0) % 12.0;
        let v = l - a * f64::min(k - 3.0, 9.0 - k).clamp(-1.0, 1.0);
        (255.0 * v).round()
    };
    [f(0.0), f(8.0), f(4.0)]
}

/// The text of the element with `id` in a DOM dump.
fn text_of<'a>(dom: &'a str, id: &str) -> &'a str {
    let i = dom
        .find(&format!("id=\"{id}\""))
        .unwrap_or_else(|| panic!("no #{id}"));
    let rest = &dom[i..];
    let start = rest.find('>').unwrap() + 1;
    &rest[start..start + rest[start..].find('<').unwrap()]
}

#[test]
fn page_draws_the_traced_slot_in_chromium() {
    let Some(bin) = chromium() else {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("CI=true but no chromium on PATH (.ci/run installs Debian's `chromium`)");
        }
        eprintln!("SKIPPED: no chromium on PATH (apt-get install chromium); set CI=true to fail");
        return;
    };
    let dir = std::env::temp_dir().join(format!("uavmec-browser-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    let page = dir.join("page.html");
    // The same trace twice: both views must draw it.
    let o = Command::new(env!("CARGO_BIN_EXE_uavmec"))
        .args(["replay", TRACE, TRACE, "--out"])
        .arg(&page)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<serde_json::Value> = fs::read_to_string(TRACE)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let (ep, t) = (1u64, 14u64);
    let slot_line = |t: u64| {
        lines
            .iter()
            .find(|l| l["kind"] == "slot" && l["episode"] == ep && l["t"] == t)
            .unwrap()
    };
    let tasks_total = lines
        .iter()
        .find(|l| l["kind"] == "episode" && l["episode"] == ep)
        .unwrap()["tasks_total"]
        .as_f64()
        .unwrap();
    let processed: u64 = (0..=t)
        .map(|k| slot_line(k)["processed"].as_u64().unwrap())
        .sum();
    let url = format!("file://{}#ep={ep}&t={t}", page.display());

    let dom = browse(&bin, &dir, &url, &["--dump-dom".into()]);
    let want = 100.0 * processed as f64 / tasks_total;
    for v in 0..2 {
        let shown: f64 = text_of(&dom, &format!("v{v}-processed")).parse().unwrap();
        assert!(
            (shown - want).abs() <= 0.05 + 1e-9,
            "view {v}: {shown} vs {want}"
        );
        let slot = text_of(&dom, &format!("v{v}-slot"));
        assert!(slot.starts_with(&format!("{t} of ")), "{slot}");
    }
    let probe: serde_json::Value = serde_json::from_str(text_of(&dom, "probe")).unwrap();
    assert_eq!(probe["t"], t);

    let shot = dir.join("shot.png");
    browse(
        &bin,
        &dir,
        &url,
        &[format!("--screenshot={}", shot.display())],
    );
    let dec = png::Decoder::new(std::io::BufReader::new(fs::File::open(&shot).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), WINDOW);
    let ch = info.color_type.samples();
    let pixel = |x: f64, y: f64| {
        let (x, y) = (x.round() as usize, y.round() as usize);
        let i = (y * info.width as usize + x) * ch;
        [buf[i] as f64, buf[i + 1] as f64, buf[i + 2] as f64]
    };
    let near = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() <= 12.0);
    let now = slot_line(t)["uavs"].as_array().unwrap().clone();
    let first = slot_line(0)["uavs"].as_array().unwrap().clone();
    let n = now.len();
    let xy = |u: &serde_json::Value| (u["x"].as_f64().unwrap(), u["y"].as_f64().unwrap());
    let mut checked = 0;
    for v in probe["views"].as_array().unwrap() {
        let g = |k: &str| v[k].as_f64().unwrap();
        let to_px = |(x, y): (f64, f64)| {
            (
                g("left") + g("pad") + x * g("scale"),
                g("top") + g("pad") + (g("area_m") - y) * g("scale"),
            )
        };
        for (m, u) in now.iter().enumerate() {
            let p = to_px(xy(u));
            // Only UAVs no other disc, label or flag can cover (≥ 30 px from the others).
            let alone = now.iter().enumerate().all(|(j, o)| {
                let q = to_px(xy(o));
                j == m || (p.0 - q.0).hypot(p.1 - q.1) >= 30.0
            });
            if !u["active"].as_bool().unwrap() || !alone {
                continue;
            }
            let c = uav_colour(m, n);
            assert!(
                near(pixel(p.0, p.1), c),
                "UAV {m} at {p:?}: {:?} vs {c:?}",
                pixel(p.0, p.1)
            );
            let p0 = to_px(xy(&first[m]));
            if (p0.0 - p.0).hypot(p0.1 - p.1) > 30.0 {
                assert!(!near(pixel(p0.0, p0.1), c), "UAV {m} still drawn at slot 0");
            }
            checked += 1;
        }
    }
    assert!(checked >= 4, "only {checked} UAVs checked");
    fs::remove_dir_all(&dir).ok();
}
