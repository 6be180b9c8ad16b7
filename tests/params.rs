//! Parameter files: bad input gets an error that names the file and the field, never a panic.

use std::path::Path;
use threepiece::params::{ParamError, Params, BUILTIN};

fn loaded_text() -> String {
    BUILTIN
        .iter()
        .find(|b| b.0 == "loaded")
        .unwrap()
        .2
        .to_string()
}

fn parse(text: &str) -> Result<Params, ParamError> {
    Params::from_toml_str(text, Path::new("wagon.toml"))
}

#[test]
fn shipped_files_are_valid_and_differ_only_in_the_car_body() {
    let l = Params::loaded();
    let e = Params::empty();
    assert_eq!(l.get("carbody.mass"), Some(66100.0)); // paper, section 4
    assert_eq!(e.get("carbody.mass"), Some(8100.0));
    for (i, info) in threepiece_generated::wagon::PARAMS.iter().enumerate() {
        if !info.name.starts_with("carbody.") {
            assert_eq!(l.values[i], e.values[i], "{}", info.name);
        }
    }
    // the files on disk are the built-in ones
    let disk = Params::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/params/loaded.toml"
    )))
    .unwrap();
    assert_eq!(disk.values, l.values);
}

#[test]
fn missing_file_names_the_file() {
    let err = Params::load(Path::new("/no/such/wagon.toml")).unwrap_err();
    assert!(matches!(err, ParamError::Io { .. }));
    assert!(err.to_string().contains("/no/such/wagon.toml"), "{err}");
}

#[test]
fn malformed_toml_names_the_file() {
    let err = parse("[carbody\nmass = 1").unwrap_err();
    assert!(matches!(err, ParamError::Syntax { .. }), "{err}");
    assert!(err.to_string().starts_with("wagon.toml:"), "{err}");
}

#[test]
fn missing_field_is_named() {
    let text = loaded_text().replace("kz = 175.0e6", "");
    let err = parse(&text).unwrap_err();
    assert!(
        matches!(&err, ParamError::Missing { field, .. } if field == "adapter.kz"),
        "{err}"
    );
    assert!(
        err.to_string().contains("wagon.toml") && err.to_string().contains("adapter.kz"),
        "{err}"
    );
}

#[test]
fn unknown_field_is_named() {
    let text = loaded_text().replace("[nest]\n", "[nest]\nkzz = 1.0\n");
    let err = parse(&text).unwrap_err();
    assert!(
        matches!(&err, ParamError::Unknown { field, .. } if field == "nest.kzz"),
        "{err}"
    );
    assert!(
        err.to_string().contains("nest.kz"),
        "lists the known fields: {err}"
    );
}

#[test]
fn negative_mass_is_refused() {
    let text = loaded_text().replace("mass = 1120.0", "mass = -1120.0");
    let err = parse(&text).unwrap_err();
    assert!(
        matches!(&err, ParamError::OutOfRange { field, .. } if field == "wheelset.mass"),
        "{err}"
    );
}

#[test]
fn negative_stiffness_is_refused() {
    let text = loaded_text().replace("kz = 3.0e6", "kz = -3.0e6");
    let err = parse(&text).unwrap_err();
    assert!(
        matches!(&err, ParamError::OutOfRange { field, .. } if field == "nest.kz"),
        "{err}"
    );
}

#[test]
fn non_positive_wheel_radius_is_refused() {
    let text = loaded_text().replace("wheel_radius = 0.425", "wheel_radius = 0.0");
    let err = parse(&text).unwrap_err();
    assert!(
        matches!(&err, ParamError::OutOfRange { field, .. } if field == "wheelset.wheel_radius"),
        "{err}"
    );
    assert!(err.to_string().contains("greater than zero"), "{err}");
}

#[test]
fn non_number_is_refused() {
    let text = loaded_text().replace("height = 0.53", "height = \"high\"");
    let err = parse(&text).unwrap_err();
    assert!(
        matches!(&err, ParamError::NotANumber { field, .. } if field == "adapter.height"),
        "{err}"
    );
}

#[test]
fn set_checks_the_constraint() {
    let mut p = Params::loaded();
    assert!(p.set("bowl.kz", -1.0).is_err());
    assert!(p.set("no.such", 1.0).is_err());
    p.set("bowl.kz", 1e9).unwrap();
    assert_eq!(p.get("bowl.kz"), Some(1e9));
}

#[test]
fn non_finite_values_are_refused() {
    for bad in ["nan", "inf", "-inf"] {
        let text = loaded_text().replace("height = 0.53", &format!("height = {bad}"));
        let err = parse(&text).unwrap_err();
        assert!(
            matches!(&err, ParamError::OutOfRange { field, .. } if field == "adapter.height"),
            "{err}"
        );
        assert!(err.to_string().contains("finite"), "{err}");
    }
}

#[test]
fn a_value_where_a_section_belongs_is_unknown() {
    let err = parse(&format!("carbodyy = 1.0\n{}", loaded_text())).unwrap_err();
    assert!(
        matches!(&err, ParamError::Unknown { field, .. } if field == "carbodyy"),
        "{err}"
    );
    let err = parse(&format!("{}\n[nosuch]\n", loaded_text())).unwrap_err();
    assert!(
        matches!(&err, ParamError::Unknown { field, .. } if field == "nosuch"),
        "{err}"
    );
}

mod friction_file {
    use super::*;
    use threepiece::friction::{FrictionParams, BUILTIN_FRICTION};

    fn parse(text: &str) -> Result<FrictionParams, ParamError> {
        FrictionParams::from_toml_str(text, Path::new("fr.toml"))
    }

    /// Bad friction files: the variant, and a message naming the file, `section.field` and what was expected.
    #[test]
    fn bad_friction_files_get_typed_errors() {
        let cases: Vec<(&str, &str, &str, Vec<&str>)> = vec![
            // wrong type, in a law's field and in an element's own field
            (
                "dv_r = 1.0e-2             # m/s [reason] the",
                "dv_r = \"fast\" #",
                "Field",
                vec!["adapter_friction.dv_r", "expected f64"],
            ),
            (
                "radius = 0.119",
                "radius = [0.119]",
                "Field",
                vec!["bowl_friction.radius"],
            ),
            // bad choices list the allowed values
            (
                "slip_test = \"velocity_and_load\"  # [reason] eq. 9",
                "slip_test = \"always\" #",
                "Field",
                vec![
                    "adapter_friction.slip_test",
                    "`velocity`",
                    "`velocity_and_load`",
                ],
            ),
            (
                "normal = \"slope\"",
                "normal = \"vertical\"",
                "Field",
                vec!["wedge_friction.normal", "`slope`", "`constant`"],
            ),
            (
                "kind = \"constant_contact\"",
                "kind = \"roller\"",
                "Field",
                vec!["side_bearer_friction.kind", "`gapped`"],
            ),
            // no law where the element needs one
            (
                "law = \"xia\"               #",
                "law = \"none\" #",
                "Field",
                vec!["adapter_friction.law", "needs a friction law"],
            ),
            // unknown keys, and a field of another law
            (
                "[adapter_clearance]",
                "[adapter_clearance]\nstop_gap = 1.0",
                "Unknown",
                vec!["adapter_clearance.stop_gap", "stop_damping"],
            ),
            (
                "[adapter_friction]",
                "[adapter_friction]\nk0 = 1.0",
                "Unknown",
                vec!["adapter_friction.k0", "law = \"xia\" takes"],
            ),
            (
                "[bowl_friction]",
                "[bowl_friction]\nlaw = \"none\"\nradius = 0.1\n[old_bowl]",
                "Unknown",
                vec!["old_bowl"],
            ),
            // numbers
            (
                "angle_deg = 37.5",
                "angle_deg = 90.0",
                "OutOfRange",
                vec!["wedge_friction.angle_deg", "between 0 and 90"],
            ),
            (
                "normal_force = 20.0e3",
                "normal_force = nan",
                "OutOfRange",
                vec!["wedge_friction.normal_force"],
            ),
            (
                "long = 0.006",
                "long = -inf",
                "OutOfRange",
                vec!["adapter_clearance.long"],
            ),
            // a missing table
            (
                "[side_bearer_friction]",
                "[side_bearer_frictionn]",
                "Unknown",
                vec!["side_bearer_frictionn"],
            ),
            // malformed TOML
            (
                "[wedge_friction]",
                "[wedge_friction",
                "Syntax",
                vec!["line"],
            ),
        ];
        for (from, to, variant, words) in cases {
            let text = BUILTIN_FRICTION.replacen(from, to, 1);
            assert_ne!(text, BUILTIN_FRICTION, "the edit {from:?} changes nothing");
            let err = parse(&text).expect_err(to);
            let msg = err.to_string();
            let v = format!("{err:?}");
            assert_eq!(v.split([' ', '{']).next().unwrap(), variant, "{msg}");
            assert!(msg.contains("fr.toml"), "{msg}");
            for w in words {
                assert!(msg.contains(w), "`{w}` not in: {msg}");
            }
        }
        // with law = "none" the bowl takes no friction field, and a table missing altogether is named
        let text = BUILTIN_FRICTION.replacen(
            "law = \"xia\"               # [reason] the paper's element on",
            "law = \"none\" #",
            1,
        );
        let msg = parse(&text).unwrap_err().to_string();
        assert!(
            msg.contains("bowl_friction.mu_static") && msg.contains("none"),
            "{msg}"
        );
        let i = BUILTIN_FRICTION.find("[side_bearer_friction]").unwrap();
        let err = parse(&BUILTIN_FRICTION[..i]).unwrap_err();
        assert!(
            matches!(&err, ParamError::Missing { field, .. } if field == "side_bearer_friction"),
            "{err}"
        );
    }

    use proptest::prelude::*;

    /// A replacement for a value in a parameter file: numbers (NaN, infinite, huge, negative), texts, lists.
    fn value() -> impl Strategy<Value = String> {
        prop_oneof![
            (-1e9f64..1e9).prop_map(|x| format!("{x:e}")),
            prop::sample::select(vec![
                "nan",
                "inf",
                "-inf",
                "0",
                "-1",
                "1e308",
                "-1e308",
                "\"xia\"",
                "\"none\"",
                "\"kolsch\"",
                "\"vampire\"",
                "\"gapped\"",
                "\"constant\"",
                "\"x\"",
                "true",
                "[]",
                "[1.0, 2.0]",
                "{ a = 1 }",
            ])
            .prop_map(str::to_string),
        ]
    }

    /// The text of `base` with the values of some `key = value` lines replaced and a few lines dropped or added.
    fn edited(base: &'static str) -> impl Strategy<Value = String> {
        let n = base.lines().count();
        prop::collection::vec((0..n, value(), 0..4u8), 1..6).prop_map(move |edits| {
            let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
            for (i, v, op) in edits {
                let line = lines[i].clone();
                lines[i] = match (op, line.split_once('=')) {
                    (0, _) => String::new(),
                    (1, _) => format!("{line}\nextra_{i} = {v}"),
                    (_, Some((k, _))) if !line.trim_start().starts_with('#') => format!("{k}= {v}"),
                    _ => line,
                };
            }
            lines.join("\n")
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Any edit of the shipped friction file: parameters or an error naming the file, never a panic.
        #[test]
        fn any_friction_file_gives_parameters_or_an_error(text in edited(BUILTIN_FRICTION)) {
            if let Err(e) = parse(&text) {
                prop_assert!(e.to_string().contains("fr.toml"), "{}", e);
            }
        }

        /// Any edit of the shipped vehicle file: parameters or an error naming the file, never a panic.
        #[test]
        fn any_vehicle_file_gives_parameters_or_an_error(text in edited(BUILTIN[1].2)) {
            if let Err(e) = super::parse(&text) {
                prop_assert!(e.to_string().contains("wagon.toml"), "{}", e);
            }
        }
    }
}
