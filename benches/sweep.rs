//! Throughput of a sweep: a 32-case linear critical-speed sweep (`threepiece sweep`, all cores) against the same 32
//! studies as separate `threepiece critical-speed` calls one after the other (a hand-written loop; each call uses
//! all cores for its own speed grid). `cargo bench --bench sweep`.
//!
//! The cases: the empty wagon of case 4.4 with sliding centre bowls and side bearers (the linear model whose
//! critical speed is in range, about 40 m/s), searched from 30 m/s in 2 m/s steps to 32 upper ends 44.0 ... 59.5
//! m/s, bisection to 0.01 m/s. Interleaved A/B over 5 rounds; medians, spread and ratio. The critical speeds of
//! both ways are checked equal.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const EXE: &str = env!("CARGO_BIN_EXE_threepiece");

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn v_max(k: usize) -> f64 {
    44.0 + 0.5 * k as f64
}

fn sweep(file: &Path, out: &Path) -> f64 {
    let _ = std::fs::remove_dir_all(out);
    let t = Instant::now();
    let o = Command::new(EXE)
        .arg("sweep")
        .arg(file)
        .arg("--out")
        .arg(out)
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    t.elapsed().as_secs_f64()
}

fn separate(out: &Path) -> f64 {
    let _ = std::fs::remove_dir_all(out);
    let t = Instant::now();
    for k in 0..32 {
        let o = Command::new(EXE)
            .args([
                "critical-speed",
                "4.4",
                "--bearings",
                "sliding",
                "--v-min",
                "30",
                "--v-step",
                "2",
            ])
            .arg("--v-max")
            .arg(v_max(k).to_string())
            .arg("--out")
            .arg(out.join(k.to_string()))
            .env("RUST_LOG", "warn")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    t.elapsed().as_secs_f64()
}

fn main() {
    let dir = std::env::temp_dir().join(format!("threepiece-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let list: Vec<String> = (0..32).map(|k| format!("{:?}", v_max(k))).collect();
    let file = dir.join("sweep.toml");
    std::fs::write(
        &file,
        format!(
            "base = \"4.4\"\nanalysis = \"critical-speed\"\n[settings]\nbearings = \"sliding\"\nv_step_m_s = 2.0\n\
             [grid]\n\"friction.adapter\" = [[0.4, 0.3]]\n\"stability.v_min_m_s\" = [30.0]\n\
             \"stability.v_max_m_s\" = [{}]\n",
            list.join(", ")
        ),
    )
    .unwrap();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        a.push(sweep(&file, &dir.join("sweep")));
        b.push(separate(&dir.join("separate")));
    }
    // the same critical speeds both ways
    let csv = std::fs::read_to_string(dir.join("sweep/results.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let (iv, ivc) = (
        head.iter()
            .position(|h| *h == "stability.v_max_m_s")
            .unwrap(),
        head.iter()
            .position(|h| *h == "critical_speed_m_s")
            .unwrap(),
    );
    // the adapter pair's text holds a comma inside quotes: one more field before the others
    let shift = 1;
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let vmax: f64 = f[iv + shift].parse().unwrap();
        let k = (0..32).find(|&k| v_max(k) == vmax).unwrap();
        let json =
            std::fs::read_to_string(dir.join(format!("separate/{k}/critical_speed.json"))).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(
            v["critical_speed_m_s"]
                .as_f64()
                .map(|x| x.to_string())
                .unwrap_or_default(),
            f[ivc + shift],
            "v_max {vmax}"
        );
    }
    let spread = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        format!("{lo:.2}-{hi:.2}")
    };
    let (ma, mb) = (median(a.clone()), median(b.clone()));
    println!("sweep_32_cases_s,{ma:.3},spread {}", spread(&a));
    println!("separate_32_calls_s,{mb:.3},spread {}", spread(&b));
    println!(
        "cases_per_s,sweep {:.1},separate {:.1}",
        32.0 / ma,
        32.0 / mb
    );
    println!("speedup_separate_over_sweep,{:.2}", mb / ma);
    let _ = std::fs::remove_dir_all(&dir);
}
