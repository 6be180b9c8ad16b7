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
/// same scenario, field for field, bit for bit. Rewritten once since, for 4.2 alone: issue 13 sums the FRA
/// harmonics in another order (a round-off change of the sampled irregularity; `phasor_sampling_equals_the_cosine_sums`
/// checks the values against the cosine sums). Rewritten again for every case in the eighth session: the scenario
/// gained `lock_modes` (`[integrator] lock_modes`, false when not given); every other field is unchanged. And in the
/// twelfth: it gained `method` (`[integrator] method`, ROS2 when not given), checked the same way (the files equal
/// the old ones with `, method: Ros2` taken out, apart from the digest). And in the fourteenth: `method` became an
/// option (`None` when not given, for the default that `Scenario::method` gives, auto since then); the files whose
/// text shows the field equal the old ones with `method: None` for `method: Ros2` and `Some(..)` taken off, the
/// others differ in their digest alone.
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

use proptest::prelude::*;
use threepiece::scenario::ScenarioError;

/// A valid scenario to edit: every table present.
const BASE: &str = r#"
case = "t"
vehicle = "empty"
speed_m_s = 20.0
distance_m = 10.0
[friction]
adapter = [[0.4, 0.3]]
wheel_rail = 0.3
[[track]]
type = "curve"
length_m = 50.0
radius_m = 500.0
direction = "left"
[irregularity]
type = "sinusoidal"
component = "alignment"
amplitude_mm = 5.0
wavelength_m = 20.0
[integrator]
rtol = 1e-3
[stability]
v_min_m_s = 16.0
v_max_m_s = 34.0
v_step_m_s = 2.0
[contact]
gauge_mm = 1435.0
rail = "uic60"
"#;

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, Path::new("bad.toml"), Path::new("."))
}

/// `BASE` with `from` replaced by `to` (which must change it).
fn edit(from: &str, to: &str) -> String {
    let t = BASE.replacen(from, to, 1);
    assert_ne!(t, BASE, "the edit {from:?} changes nothing");
    t
}

#[test]
fn the_base_scenario_is_valid() {
    let sc = parse(BASE).unwrap();
    assert_eq!(sc.adapter_pairs, vec![(0.4, 0.3)]);
    assert_eq!(sc.stability.v_max, 34.0);
}

/// The integrator a scenario runs with: the one `[integrator] method` names, else auto, or ros2 where the friction
/// branches are locked (`lock_modes`, which only the W-methods take).
#[test]
fn the_default_integrator_follows_the_locking() {
    use threepiece::integrate::Method;
    let sc = parse(BASE).unwrap();
    assert_eq!((sc.method, sc.method()), (None, Method::Auto));
    let locked = parse(&edit("rtol = 1e-3", "rtol = 1e-3\nlock_modes = true")).unwrap();
    assert_eq!(locked.method(), Method::Ros2);
    let named = parse(&edit("rtol = 1e-3", "rtol = 1e-3\nmethod = \"bs32\"")).unwrap();
    assert_eq!(named.method(), Method::Bs32);
    let both = parse(&edit(
        "rtol = 1e-3",
        "rtol = 1e-3\nmethod = \"ros34pw2\"\nlock_modes = true",
    ))
    .unwrap();
    assert_eq!(both.method(), Method::Ros34pw2);
    let (_, msg) = refused(&edit(
        "rtol = 1e-3",
        "rtol = 1e-3\nmethod = \"auto\"\nlock_modes = true",
    ));
    assert!(
        msg.contains("integrator.method") && msg.contains("W-method"),
        "{msg}"
    );
}

/// The error of a bad text: its variant's name (as Debug prints it) and its message, which names the file.
fn refused(text: &str) -> (String, String) {
    let err = parse(text).expect_err(text);
    let msg = err.to_string();
    // a vehicle or friction file's own error names that file
    assert!(
        msg.contains("bad.toml") || matches!(err, ScenarioError::Param(_)),
        "the message names the file: {msg}"
    );
    assert!(!msg.contains("panicked"), "{msg}");
    let variant = format!("{err:?}");
    let variant = variant.split([' ', '(', '{']).next().unwrap().to_string();
    (variant, msg)
}

/// Every kind of bad input: the expected variant, and a message naming the field (and what was expected).
#[test]
fn bad_scenarios_get_typed_errors_naming_file_and_field() {
    let cases: Vec<(String, &str, Vec<&str>)> = vec![
        // unknown keys: at the top level and in every table
        (edit("speed_m_s = 20.0", "speed_m_s = 20.0\nspeed = 3"), "Field", vec!["`speed`", "unknown field"]),
        (edit("wheel_rail = 0.3", "wheel_rail = 0.3\nbrake = 1"), "Field", vec!["friction.brake", "unknown field"]),
        (edit("radius_m = 500.0", "radius_m = 500.0\ncant = 1"), "Field", vec!["track[0].cant", "unknown field"]),
        (edit("wavelength_m = 20.0", "wavelength_m = 20.0\nphase = 1"), "Field", vec!["irregularity.phase", "unknown field"]),
        (edit("rtol = 1e-3", "rtol = 1e-3\natol = 1"), "Field", vec!["integrator.atol", "unknown field"]),
        (edit("v_step_m_s = 2.0", "v_step_m_s = 2.0\nv_stop = 1"), "Field", vec!["stability.v_stop", "unknown field"]),
        (edit("gauge_mm = 1435.0", "gauge_mm = 1435.0\nwheel = \"s1002\""), "Field", vec!["contact.wheel", "unknown field"]),
        // wrong types
        (edit("speed_m_s = 20.0", "speed_m_s = \"fast\""), "Field", vec!["`speed_m_s`", "expected f64"]),
        (edit("v_step_m_s = 2.0", "v_step_m_s = \"2\""), "Field", vec!["stability.v_step_m_s", "string"]),
        (edit("case = \"t\"", "case = 4.1"), "Field", vec!["`case`", "expected a string"]),
        (edit("length_m = 50.0", "length_m = true"), "Field", vec!["track[0].length_m"]),
        (edit("adapter = [[0.4, 0.3]]", "adapter = [[0.4]]"), "Field", vec!["friction.adapter", "length 2"]),
        (edit("adapter = [[0.4, 0.3]]", "adapter = 0.4"), "Field", vec!["friction.adapter"]),
        (edit("[stability]", "stability = 3\n[stab]"), "Field", vec!["stab"]),
        // `vehicle = 5` is no vehicle: the message lists the built-in ones
        (edit("vehicle = \"empty\"", "vehicle = 5"), "Field", vec!["`vehicle`", "loaded", "empty-1067", "parameter file"]),
        // bad choices: the message lists the allowed values
        (edit("rail = \"uic60\"", "rail = \"ri60\""), "Field", vec!["contact.rail", "`uic60`", "`uic60_true`"]),
        (edit("type = \"sinusoidal\"", "type = \"random\""), "Field", vec!["irregularity.type", "`none`", "`sinusoidal`", "`fra`", "`measured`"]),
        (edit("component = \"alignment\"", "component = \"twist\""), "Field", vec!["irregularity.component", "`crosslevel`", "`gauge`"]),
        (edit("type = \"curve\"", "type = \"spiral\""), "Field", vec!["track[0].type", "`straight`", "`transition`"]),
        (edit("direction = \"left\"", "direction = \"up\""), "Field", vec!["track[0].direction", "`left`", "`right`"]),
        (edit("wheel_rail = 0.3", "wheel_rail = 0.3\nwedge_law = \"coulomb\""), "Field", vec!["friction.wedge_law", "`xia`", "`vampire`"]),
        // empty lists
        (edit("adapter = [[0.4, 0.3]]", "adapter = []"), "EmptyList", vec!["friction.adapter", "at least one"]),
        (edit("distance_m = 10.0", "distance_m = 10.0\nspeeds_m_s = []"), "EmptyList", vec!["speeds_m_s"]),
        // numbers out of range, not finite
        (edit("distance_m = 10.0", "distance_m = -1"), "OutOfRange", vec!["distance_m", "-1", "greater than zero"]),
        (edit("distance_m = 10.0", "distance_m = 1e308"), "OutOfRange", vec!["distance_m", "at most 100000"]),
        (edit("speed_m_s = 20.0", "speed_m_s = nan"), "OutOfRange", vec!["speed_m_s", "NaN"]),
        (edit("speed_m_s = 20.0", "speed_m_s = inf"), "OutOfRange", vec!["speed_m_s", "inf"]),
        (edit("rtol = 1e-3", "rtol = 0"), "OutOfRange", vec!["integrator.rtol", "(0, 0.1]"]),
        (edit("v_max_m_s = 34.0", "v_max_m_s = 10.0"), "OutOfRange", vec!["stability.v_max_m_s", "v_min_m_s = 16"]),
        (edit("gauge_mm = 1435.0", "gauge_mm = 1e300"), "OutOfRange", vec!["contact.gauge_mm", "600 and 1700"]),
        (edit("adapter = [[0.4, 0.3]]", "adapter = [[0.2, 0.3]]"), "OutOfRange", vec!["friction.adapter[0][0]", "kinetic 0.3"]),
        (edit("adapter = [[0.4, 0.3]]", "adapter = [[0.4, 0.3], [0.5, 1.5]]"), "OutOfRange", vec!["friction.adapter[1][1]", "[0, 1]"]),
        (edit("distance_m = 10.0", "distance_m = 10.0\nspeeds_m_s = [20.0, -3.0]"), "OutOfRange", vec!["speeds_m_s[1]"]),
        (edit("radius_m = 500.0", "radius_m = 0.0"), "OutOfRange", vec!["track[0].radius_m", "curve"]),
        (edit("amplitude_mm = 5.0", "amplitude_mm = -inf"), "OutOfRange", vec!["irregularity.amplitude_mm"]),
        (
            edit("type = \"sinusoidal\"\ncomponent = \"alignment\"\namplitude_mm = 5.0\nwavelength_m = 20.0", "type = \"fra\"\nclass = 5\nend_m = 1e12"),
            "OutOfRange",
            vec!["irregularity.end_m", "at most"],
        ),
        // missing required fields
        (edit("speed_m_s = 20.0", ""), "Missing", vec!["speed_m_s"]),
        (edit("length_m = 50.0", ""), "Missing", vec!["track[0].length_m"]),
        (edit("type = \"curve\"", ""), "Missing", vec!["track[0].type"]),
        // a field of another kind
        (edit("type = \"curve\"", "type = \"straight\""), "NotForKind", vec!["track[0].radius_m", "straight"]),
        (edit("type = \"sinusoidal\"", "type = \"none\""), "NotForKind", vec!["irregularity.component", "none"]),
        // files the scenario names
        (edit("vehicle = \"empty\"", "vehicle = \"no/such/wagon.toml\""), "Field", vec!["`vehicle`", "no/such/wagon.toml", "is not a file", "loaded"]),
        (edit("vehicle = \"empty\"", "vehicle = \"straight\""), "Field", vec!["`vehicle`", "straight", "built-in vehicle", "empty-1067"]),
        (edit("component = \"alignment\"", "component = \"gauge\""), "Field", vec!["irregularity.component", "gauge", "does not enter the wheel/rail contact"]),
        (edit("wheel_rail = 0.3", "wheel_rail = 0.3\nfile = \"no_such_friction.toml\""), "Param", vec!["no_such_friction.toml"]),
        // malformed TOML
        (edit("[contact]", "[contact"), "Syntax", vec!["not valid TOML", "line"]),
        (edit("speed_m_s = 20.0", "speed_m_s = 20.0\nspeed_m_s = 21.0"), "Syntax", vec!["duplicate"]),
    ];
    for (text, variant, words) in cases {
        let (v, msg) = refused(&text);
        assert_eq!(v, variant, "{msg}");
        for w in words {
            assert!(msg.contains(w), "`{w}` not in: {msg}");
        }
    }
}

/// The `Param` variant wraps the vehicle file's own error: a file that exists but is not a parameter file (here the
/// scenario itself). A vehicle that is neither a built-in set nor a file is the scenario's field error (above).
#[test]
fn a_vehicle_file_that_is_no_parameter_file_is_a_param_error() {
    let dir = std::env::temp_dir().join(format!("threepiece-veh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("wagon.toml"), "not = [a parameter file\n").unwrap();
    let text = edit("vehicle = \"empty\"", "vehicle = \"wagon.toml\"");
    let err = Scenario::from_toml_str(&text, Path::new("bad.toml"), &dir).unwrap_err();
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        matches!(err, ScenarioError::Param(_)) && err.to_string().contains("wagon.toml"),
        "{err}"
    );
}

/// One TOML value, valid or not for any key: numbers (finite, huge, negative, NaN, infinite), texts (the choices and
/// others), booleans, lists and tables.
fn value() -> impl Strategy<Value = String> {
    let number = prop_oneof![
        (-100.0f64..100.0).prop_map(|x| format!("{x:e}")),
        (-10i64..40).prop_map(|i| i.to_string()),
        prop::sample::select(vec![
            "nan",
            "inf",
            "-inf",
            "+inf",
            "0",
            "-0.0",
            "1e308",
            "-1e308",
            "1e-320",
            "9223372036854775807",
            "-9223372036854775808",
            "1e6",
            "1e12",
            "5e4",
        ])
        .prop_map(str::to_string),
    ];
    let text = prop::sample::select(vec![
        "\"loaded\"",
        "\"empty\"",
        "\"empty-1067\"",
        "\"straight\"",
        "\"curve\"",
        "\"transition\"",
        "\"left\"",
        "\"right\"",
        "\"none\"",
        "\"sinusoidal\"",
        "\"fra\"",
        "\"measured\"",
        "\"alignment\"",
        "\"crosslevel\"",
        "\"gauge\"",
        "\"uic60\"",
        "\"uic60_true\"",
        "\"xia\"",
        "\"vampire\"",
        "\"\"",
        "\"x\"",
        "true",
    ])
    .prop_map(str::to_string);
    let leaf = prop_oneof![4 => number, 2 => text];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(|v| format!("[{}]", v.join(", "))),
            prop::collection::vec(inner, 0..3).prop_map(|v| {
                let kv: Vec<String> = v
                    .iter()
                    .enumerate()
                    .map(|(i, x)| format!("k{i} = {x}"))
                    .collect();
                format!("{{ {} }}", kv.join(", "))
            }),
        ]
    })
}

/// What a key takes: a number (drawn mostly from a range around its valid one), one of some texts, a list of
/// (static, kinetic) pairs or of numbers.
#[derive(Clone, Copy, Debug)]
enum Kind {
    N(f64, f64),
    C(&'static [&'static str]),
    Pairs,
    List,
}
use Kind::*;

/// Keys of the scenario format by table ("" the top level, "track" the `[[track]]` sections), and a few others.
const KEYS: &[(&str, &[(&str, Kind)])] = &[
    (
        "",
        &[
            ("case", C(&["t"])),
            ("description", C(&["d"])),
            (
                "vehicle",
                C(&["loaded", "empty", "empty-1067", "no_such_wagon.toml"]),
            ),
            ("speed_m_s", N(-5.0, 60.0)),
            ("speeds_m_s", List),
            ("distance_m", N(-5.0, 100.0)),
            ("output_interval_m", N(-0.1, 2.0)),
            ("extra", N(0.0, 1.0)),
        ],
    ),
    (
        "friction",
        &[
            ("adapter", Pairs),
            ("wedge", N(-0.1, 1.1)),
            ("wedge_law", C(&["xia", "vampire", "coulomb"])),
            ("wheel_rail", N(-0.1, 1.1)),
            ("extra", N(0.0, 1.0)),
        ],
    ),
    (
        "track",
        &[
            ("type", C(&["straight", "transition", "curve", "spiral"])),
            ("length_m", N(-5.0, 100.0)),
            ("radius_m", N(-50.0, 2000.0)),
            ("direction", C(&["left", "right", "up"])),
            ("superelevation_mm", N(-10.0, 150.0)),
            ("extra", N(0.0, 1.0)),
        ],
    ),
    (
        "irregularity",
        &[
            (
                "type",
                C(&["none", "sinusoidal", "fra", "measured", "random"]),
            ),
            (
                "component",
                C(&["alignment", "crosslevel", "vertical", "gauge", "twist"]),
            ),
            ("amplitude_mm", N(-1.0, 20.0)),
            ("wavelength_m", N(-1.0, 40.0)),
            ("start_m", N(-50.0, 100.0)),
            ("cycles", N(-1.0, 12.0)),
            ("class", N(0.0, 7.0)),
            ("seed", N(-1.0, 5.0)),
            ("end_m", N(-10.0, 300.0)),
            ("extra", N(0.0, 1.0)),
        ],
    ),
    (
        "integrator",
        &[("rtol", N(-0.01, 0.12)), ("extra", N(0.0, 1.0))],
    ),
    (
        "stability",
        &[
            ("v_min_m_s", N(-1.0, 40.0)),
            ("v_max_m_s", N(-1.0, 70.0)),
            ("v_step_m_s", N(-0.5, 5.0)),
            ("tolerance_m_s", N(-0.1, 1.0)),
            ("hunting_amplitude_mm", N(-1.0, 8.0)),
            ("window_m", N(-1.0, 100.0)),
            ("ramp_deceleration_m_s2", N(-0.1, 1.0)),
        ],
    ),
    (
        "contact",
        &[
            ("gauge_mm", N(500.0, 1800.0)),
            ("flange_back_mm", N(400.0, 1500.0)),
            ("rail", C(&["uic60", "uic60_true", "ri60"])),
            ("rail_inclination_1_in", N(0.0, 60.0)),
            ("yaw_max_mrad", N(-1.0, 220.0)),
            ("yaw_step_mrad", N(-0.5, 5.0)),
        ],
    ),
    ("bogus", &[("x", N(0.0, 1.0))]),
];

/// A value for a key of kind `kind`: of its type (a number rounded to a few digits, now and then on a whole
/// number) five times in six, else anything (`value()`).
fn typed(kind: Kind) -> BoxedStrategy<String> {
    let num = |lo: f64, hi: f64| {
        prop_oneof![
            3 => (lo..hi).prop_map(|x| format!("{:.3}", x)),
            1 => (lo..hi).prop_map(|x| format!("{}", x.round() as i64)),
        ]
    };
    let good: BoxedStrategy<String> = match kind {
        N(lo, hi) => num(lo, hi).boxed(),
        C(list) => prop::sample::select(list.to_vec())
            .prop_map(|c| format!("\"{c}\""))
            .boxed(),
        Pairs => prop::collection::vec((0.0f64..1.05, 0.0f64..1.05), 0..3)
            .prop_map(|v| {
                let p: Vec<String> = v.iter().map(|(a, b)| format!("[{a:.2}, {b:.2}]")).collect();
                format!("[{}]", p.join(", "))
            })
            .boxed(),
        List => prop::collection::vec(num(-5.0, 40.0), 0..3)
            .prop_map(|v| format!("[{}]", v.join(", ")))
            .boxed(),
    };
    prop_oneof![5 => good, 1 => value()].boxed()
}

/// A scenario text: per table a random choice of its keys with values mostly of their type.
fn scenario_text() -> impl Strategy<Value = String> {
    let table = |i: usize| {
        let (name, keys) = KEYS[i];
        let kv =
            prop::sample::select(keys.to_vec()).prop_flat_map(|(k, kind)| (Just(k), typed(kind)));
        (any::<bool>(), prop::collection::vec(kv, 0..keys.len() + 1)).prop_map(
            move |(present, kv)| {
                if !present && !name.is_empty() {
                    return String::new();
                }
                let mut seen = std::collections::BTreeSet::new();
                let body: Vec<String> = kv
                    .into_iter()
                    // unknown keys only now and then (the valid ones get further)
                    .filter(|(k, _)| seen.insert(*k))
                    .map(|(k, v)| format!("{k} = {v}\n"))
                    .collect();
                let head = match name {
                    "" => String::new(),
                    "track" => "[[track]]\n".into(),
                    n => format!("[{n}]\n"),
                };
                format!("{head}{}", body.concat())
            },
        )
    };
    let parts: Vec<_> = (0..KEYS.len()).map(table).collect();
    (parts, any::<bool>()).prop_map(|(parts, base)| {
        // half the texts start with a valid speed and distance, so that the checks past them are reached
        let head = if base {
            "speed_m_s = 20.0\ndistance_m = 10.0\n"
        } else {
            ""
        };
        let mut top = parts[0].clone();
        if base {
            for k in ["speed_m_s", "distance_m"] {
                top = top
                    .lines()
                    .filter(|l| !l.starts_with(&format!("{k} =")))
                    .map(|l| format!("{l}\n"))
                    .collect();
            }
        }
        format!("{head}{top}{}", parts[1..].concat())
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2048))]

    /// Any text: a scenario or an error naming the file, never a panic (the test harness reports a panic as a failure).
    #[test]
    fn any_scenario_text_gives_a_scenario_or_an_error(text in scenario_text()) {
        match parse(&text) {
            Ok(sc) => {
                prop_assert!(sc.speed.is_finite() && sc.speed > 0.0 && sc.distance.is_finite() && sc.distance > 0.0);
                prop_assert!(!sc.adapter_pairs.is_empty() && !sc.speeds.is_empty());
                prop_assert!(sc.rtol > 0.0 && sc.rtol <= 0.1);
            }
            // a vehicle or friction file's own error names that file
            Err(ScenarioError::Param(e)) => prop_assert!(e.to_string().contains(".toml"), "{}", e),
            Err(e) => prop_assert!(e.to_string().contains("bad.toml"), "{}", e),
        }
    }
}

/// Runs the binary with `args`; its exit code, or a failure if it runs for more than 30 s.
fn run_bin(args: &[String]) -> Result<i32, String> {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    let t = std::time::Instant::now();
    loop {
        if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
            let mut err = String::new();
            use std::io::Read;
            child.stderr.take().unwrap().read_to_string(&mut err).ok();
            return match st.code() {
                Some(c) if c <= 2 && !err.contains("panicked") => Ok(c),
                c => Err(format!("{args:?}: exit {c:?}: {err}")),
            };
        }
        if t.elapsed().as_secs() > 30 {
            child.kill().ok();
            child.wait().ok();
            return Err(format!("{args:?}: still running after 30 s"));
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// A number on the command line: small (the valid ones run quickly), special or no number.
fn cli_number(lo: f64, hi: f64) -> impl Strategy<Value = String> {
    prop_oneof![
        3 => (lo..hi).prop_map(|x| format!("{x}")),
        1 => prop::sample::select(vec!["nan", "inf", "-inf", "0", "-0", "-1", "1e308", "-1e-300", "abc", ""])
            .prop_map(str::to_string),
    ]
}

/// A command with random numbers: `run` (a short distance), `eigen` (a speed) or `conicity` (amplitudes).
fn cli_args() -> impl Strategy<Value = Vec<String>> {
    let out = std::env::temp_dir().join(format!("threepiece-scen-prop-{}", std::process::id()));
    let out = out.display().to_string();
    prop_oneof![
        // huge and infinite distances included: they are refused at once (`scenario::MAX_DISTANCE`; they ran for
        // ever before, see `cli_refuses_a_huge_distance`)
        (cli_number(-1.0, 3.0), cli_number(-0.05, 0.12)).prop_map(move |(d, r)| {
            vec![
                "run".into(),
                "4.1".into(),
                format!("--distance-m={d}"),
                format!("--rtol={r}"),
                "--out".into(),
                out.clone(),
            ]
        }),
        cli_number(-50.0, 250.0).prop_map(|s| vec![
            "eigen".into(),
            "4.1".into(),
            format!("--speed={s}")
        ]),
        (
            cli_number(-1.0, 8.0),
            cli_number(-0.5, 2.0),
            cli_number(-1.0, 9.0)
        )
            .prop_map(|(a, b, c)| {
                vec![
                    "conicity".into(),
                    "--wheel".into(),
                    "s1002".into(),
                    "--rail".into(),
                    "uic60".into(),
                    format!("--amplitudes-mm={a}:{b}:{c}"),
                ]
            }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The CLI with random numbers: exit 0 (ran), 1 (refused) or 2 (usage), never a panic (101) or a hang.
    #[test]
    fn cli_numbers_give_a_result_or_an_error(args in cli_args()) {
        let code = run_bin(&args);
        prop_assert!(code.is_ok(), "{}", code.unwrap_err());
    }
}

/// `run --distance-m` beyond the longest scenario run (`MAX_DISTANCE`), or infinite, is refused at once (it ran for
/// ever before: found by the CLI property test).
#[test]
fn cli_refuses_a_huge_distance() {
    let out = std::env::temp_dir().join(format!("threepiece-scen-far-{}", std::process::id()));
    for d in ["1e308", "inf", "1e6"] {
        let args: Vec<String> = [
            "run",
            "4.1",
            "--distance-m",
            d,
            "--out",
            &out.display().to_string(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        assert_eq!(run_bin(&args), Ok(1), "{args:?}");
    }
}
