//! Provenance of the generated code, checked without CasADi: every generated file names the model sources, the IR
//! and the generator revision it came from, and these must be the ones in the checkout. An edit of `model/` or
//! `codegen/` without `scripts/regen` fails here (CI's `scripts/regen --check` also compares every byte).

use sha2::{Digest, Sha256};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The exporter's recipe (`sources_sha256` in model/threepiece_model/export.py): SHA-256 over the package's `.py`
/// files in name order, each as its name, a NUL, its bytes, a NUL.
fn model_sources_sha256() -> String {
    let dir = root().join("model/threepiece_model");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".py"))
        .collect();
    names.sort();
    let mut h = Sha256::new();
    for n in names {
        h.update(n.as_bytes());
        h.update([0u8]);
        h.update(std::fs::read(dir.join(&n)).unwrap());
        h.update([0u8]);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// FNV-1a 64, as the generator computes it.
fn fnv64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

fn generator_fingerprint() -> String {
    let mut text = Vec::new();
    for f in ["main.rs", "emit.rs", "ir.rs"] {
        text.extend(std::fs::read(root().join("codegen/src").join(f)).unwrap());
    }
    fnv64(&text)
}

#[test]
fn the_generated_code_comes_from_the_checked_out_model_and_generator() {
    let sources = model_sources_sha256();
    let generator = generator_fingerprint();
    assert_eq!(
        threepiece_generated::wagon::MODEL_SOURCES_SHA256,
        sources,
        "model/ changed since the last regeneration: run scripts/regen"
    );
    assert_eq!(
        threepiece_generated::wheelset::MODEL_SOURCES_SHA256,
        sources
    );
    assert_eq!(
        threepiece_generated::wagon::GENERATOR_FINGERPRINT,
        generator,
        "codegen/ changed since the last regeneration: run scripts/regen"
    );
    // every function file names the generator, its IR file's hash and the model sources in its first line
    let mut checked = 0;
    for f in threepiece_generated::FUNCTIONS.iter() {
        let path = root()
            .join("generated/src")
            .join(f.model)
            .join(format!("{}.rs", f.name));
        let head = std::fs::read_to_string(&path)
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_string();
        let ir = std::fs::read(
            root()
                .join("generated/ir")
                .join(format!("{}__{}.json", f.model, f.name)),
        )
        .unwrap();
        for want in [
            format!("generator fnv64 {generator}"),
            format!("`ir/{}__{}.json` (fnv64 {}", f.model, f.name, fnv64(&ir)),
            format!("model sources sha256 {sources}"),
        ] {
            assert!(
                head.contains(&want),
                "{}: {want} missing from {head}",
                path.display()
            );
        }
        checked += 1;
    }
    assert!(checked >= 9, "{checked} generated functions");
}

/// The check can fail: a changed source gives another hash.
#[test]
fn the_hashes_see_a_one_byte_change() {
    assert_ne!(fnv64(b"wagon.py"), fnv64(b"wagon.pz"));
    let a: String = Sha256::digest(b"a\0x\0")
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let b: String = Sha256::digest(b"a\0y\0")
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_ne!(a, b);
}
