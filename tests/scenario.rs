//! Scenario files: every built-in case and shipped scenario parses to the same `Scenario` as before the serde
//! rewrite, and bad input gets a typed error naming the file and the field, never a panic.

use std::path::{Path, PathBuf};
use threepiece::scenario::{Scenario, BUILTIN};

/// Every built-in case (by name) and every shipped scenario file (relative to the crate root).
fn shipped() -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = BUILTIN
        .iter()
        .map(|b| (b.0.to_string(), b.0.to_string()))
        .collect();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<PathBuf> = std::fs::read_dir(root.join("docs/results"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    for f in files {
        let stem = f.file_stem().unwrap().to_string_lossy().to_string();
        v.push((stem, f.display().to_string()));
    }
    v
}

fn debug_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/scenario_debug")
}

/// A long Debug text (case 4.2's FRA realisation: 2 MB) as its head, length and FNV-1a 64 hash; a short one as is.
fn digest(text: &str) -> String {
    const MAX: usize = 16_000;
    if text.len() <= MAX {
        return text.to_string();
    }
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    let head: String = text.chars().take(MAX).collect();
    format!(
        "{head}\n... {} bytes in all, FNV-1a 64 {h:016x}\n",
        text.len()
    )
}

/// Regression guard: `tests/data/scenario_debug/<name>.txt` holds `format!("{:?}", scenario)` of every built-in case
/// and shipped scenario file as the hand-written `toml::Table` parser gave it, captured before the serde rewrite
/// (`SCENARIO_DEBUG_WRITE=1` rewrites them; do so only for a deliberate change of a case). The parser must give the
/// same scenario, field for field, bit for bit.
#[test]
fn shipped_scenarios_parse_as_before() {
    let write = std::env::var_os("SCENARIO_DEBUG_WRITE").is_some();
    for (name, arg) in shipped() {
        let sc = Scenario::load(&arg).unwrap_or_else(|e| panic!("{name}: {e}"));
        // the source path of a file's vehicle and the case name of a file are absolute: make them relative
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/");
        let text = digest(&format!("{sc:?}").replace(root, ""));
        let path = debug_dir().join(format!("{name}.txt"));
        if write {
            std::fs::write(&path, &text).unwrap();
        } else {
            let before = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
            assert!(
                before == text,
                "{name}: the scenario differs from {path:?}:\n{text}"
            );
        }
    }
}
