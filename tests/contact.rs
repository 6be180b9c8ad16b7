//! Wheel/rail contact against independent references: Kalker's table and asymptotes, Hertz coefficients from
//! elliptic integrals, pure cones on knife-edge rails (Delta r = 2 gamma y, conicity gamma, Klingel's wavelength),
//! mirror symmetry, the analytic S1002 against the shipped file, and the limits of Shen-Hedrick-Elkins.
// Tests index several arrays at once and spell out their sample tuples.
#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use std::path::Path;
use threepiece::contact::conicity::DeltaR;
use threepiece::contact::creep::{self, ContactPatch, CreepLaw, Creepages, WheelKinematics};
use threepiece::contact::hertz::{self, Material};
use threepiece::contact::profile::{self, Profile, ProfileError};
use threepiece::contact::table::{self, ContactTable, TableError, TableOptions};
use threepiece::contact::{default_rail, default_wheel};

// ---------------------------------------------------------------------------------------------------------
// Kalker and Hertz
// ---------------------------------------------------------------------------------------------------------

#[test]
fn kalker_coefficients_at_the_table_nodes_and_between() {
    // nodes, nu = 0.25 (Kalker 1990, Table E.3): a/b = 0.5 and b/a = 0.5
    let k = creep::kalker(0.5, 0.25);
    assert!(
        (k.c11 - 3.62).abs() < 1e-9 && (k.c22 - 3.01).abs() < 1e-9 && (k.c23 - 0.929).abs() < 1e-9,
        "{k:?}"
    );
    let k = creep::kalker(2.0, 0.25);
    assert!(
        (k.c11 - 5.10).abs() < 1e-9 && (k.c22 - 4.90).abs() < 1e-9 && (k.c23 - 2.62).abs() < 1e-9,
        "{k:?}"
    );
    // nu = 0 and 0.5 nodes
    let k = creep::kalker(1.0, 0.0);
    assert!((k.c11 - 3.40).abs() < 1e-9 && (k.c23 - 1.33).abs() < 1e-9);
    let k = creep::kalker(1.0, 0.5);
    assert!((k.c11 - 5.20).abs() < 1e-9 && (k.c22 - 3.98).abs() < 1e-9);
    // between nodes: linear in g at a node of nu
    let k = creep::kalker(0.55, 0.25);
    assert!((k.c11 - 0.5 * (3.62 + 3.72)).abs() < 1e-9, "{k:?}");
    // between nu nodes: the parabola in 1/C passes between the neighbouring values
    let k = creep::kalker(1.0, 0.3);
    assert!(
        k.c11 > 4.12 && k.c11 < 5.20 && k.c22 > 3.67 && k.c22 < 3.98,
        "{k:?}"
    );
    // C33 at nu = 0.25 nodes
    assert!((creep::kalker(0.5, 0.25).c33 - 1.93).abs() < 1e-9);
}

#[test]
fn kalker_asymptotes_below_g_0_1() {
    let pi = std::f64::consts::PI;
    let nu = 0.3;
    // a/b -> 0: C11 = pi^2 / (4 (1 - nu)), C22 = pi^2 / 4 (Kalker's thin-strip limit)
    let k = creep::kalker(0.01, nu);
    assert!((k.c11 - pi * pi / 4.0 / (1.0 - nu)).abs() < 1e-12);
    assert!((k.c22 - pi * pi / 4.0).abs() < 1e-12);
    assert!(k.c23 > 0.0 && k.c23 < creep::kalker(0.1, nu).c23);
    // b/a -> 0: the coefficients grow like 1/g
    let k1 = creep::kalker(20.0, nu);
    let k2 = creep::kalker(40.0, nu);
    assert!(
        k2.c22 / k1.c22 > 1.7 && k2.c22 / k1.c22 < 2.0,
        "{k1:?} {k2:?}"
    );
    // the asymptotes join the table near g = 0.1 within a few per cent
    for (lo, hi) in [(0.0999, 0.1001), (1.0 / 0.0999, 1.0 / 0.1001)] {
        let (a, b) = (creep::kalker(lo, 0.25), creep::kalker(hi, 0.25));
        assert!(
            (a.c11 / b.c11 - 1.0).abs() < 0.05 && (a.c22 / b.c22 - 1.0).abs() < 0.05,
            "{a:?} {b:?}"
        );
    }
}

#[test]
fn elliptic_integrals_and_hertz_coefficients() {
    // K(0) = E(0) = pi/2; K(0.5) = 1.854074677301372, E(0.5) = 1.350643881047675 (Abramowitz & Stegun 17.3)
    let (k, e) = hertz::elliptic_ke(0.0);
    assert!(
        (k - std::f64::consts::FRAC_PI_2).abs() < 1e-15
            && (e - std::f64::consts::FRAC_PI_2).abs() < 1e-15
    );
    let (k, e) = hertz::elliptic_ke(0.5);
    assert!((k - 1.854074677301372).abs() < 1e-13 && (e - 1.350643881047675).abs() < 1e-13);
    // 90 degrees: circular contact, m = n = 1
    let c = hertz::coefficients_for_angle(std::f64::consts::FRAC_PI_2);
    assert!((c.m - 1.0).abs() < 1e-12 && (c.n - 1.0).abs() < 1e-12);
    // 45 degrees: m ~ 1.926, n ~ 0.604 (the classical table)
    let c = hertz::coefficients_for_angle(std::f64::consts::FRAC_PI_4);
    assert!(
        (c.m - 1.926).abs() < 3e-3 && (c.n - 0.604).abs() < 2e-3,
        "{c:?}"
    );
    // 30 and 60 degrees from the same table: 2.731 / 0.493 and 1.486 / 0.717
    let c = hertz::coefficients_for_angle(30f64.to_radians());
    assert!(
        (c.m - 2.731).abs() < 5e-3 && (c.n - 0.493).abs() < 2e-3,
        "{c:?}"
    );
    let c = hertz::coefficients_for_angle(60f64.to_radians());
    assert!(
        (c.m - 1.486).abs() < 3e-3 && (c.n - 0.717).abs() < 2e-3,
        "{c:?}"
    );
}

#[test]
fn hertz_sphere_on_plane_and_the_paper_update() {
    // a sphere of radius R on a plane: a^3 = 3 N R / (4 E*), delta = a^2 / R, E* = E / (2 (1 - nu^2))
    let mat = Material::STEEL;
    let r = 0.46;
    let n = 80e3;
    let e = hertz::ellipse(n, 0.5 / r, 0.5 / r, &mat);
    let estar = mat.young / (2.0 * (1.0 - mat.poisson * mat.poisson));
    let a = (3.0 * n * r / (4.0 * estar)).cbrt();
    assert!((e.a - a).abs() < 1e-12 && (e.b - a).abs() < 1e-12);
    assert!((e.delta - a * a / r).abs() < 1e-15);
    // eq. 14 with no dynamic penetration returns the static load; with the approach of a larger load, that load
    let (n0, _) = hertz::normal_force(n, e.k_hertz, 0.0);
    assert!((n0 - n).abs() < 1e-6 * n);
    let e2 = hertz::ellipse(2.0 * n, 0.5 / r, 0.5 / r, &mat);
    let (n2, dn) = hertz::normal_force(n, e.k_hertz, e2.delta - e.delta);
    assert!((n2 - 2.0 * n).abs() < 1e-6 * n, "{n2}");
    assert!(dn > 0.0);
    assert_eq!(
        hertz::normal_force(n, e.k_hertz, -1.0),
        (0.0, 0.0),
        "lift-off: no force"
    );
    // eq. 15: semi-axes scale with the cube root of the load, as Hertz's own solution does
    let (a2, b2) = hertz::scaled_axes(e.a, e.b, n, 2.0 * n);
    assert!((a2 - e2.a).abs() < 1e-12 && (b2 - e2.b).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------------------------
// creep forces
// ---------------------------------------------------------------------------------------------------------

fn patch() -> ContactPatch {
    ContactPatch {
        a_ref: 6e-3,
        b_ref: 4e-3,
        n_ref: 80e3,
        mu: 0.3,
        material: Material::STEEL,
    }
}

#[test]
fn shen_hedrick_elkins_limits() {
    let p = patch();
    let n = 80e3;
    // small creepage: equal to the linear law
    let xi = Creepages {
        xi_x: 1e-6,
        xi_y: -2e-6,
        spin: 0.0,
    };
    let lin = creep::forces(CreepLaw::Linear, &p, &xi, n);
    let she = creep::forces(CreepLaw::ShenHedrickElkins, &p, &xi, n);
    assert!((she.fx / lin.fx - 1.0).abs() < 1e-3 && (she.fy / lin.fy - 1.0).abs() < 1e-3);
    // large creepage: tends to mu N and never exceeds it
    let mut last = 0.0;
    for k in 0..200 {
        let s = 1e-5 * 1.08f64.powi(k);
        let f = creep::forces(
            CreepLaw::ShenHedrickElkins,
            &p,
            &Creepages {
                xi_x: 0.6 * s,
                xi_y: 0.8 * s,
                spin: 0.0,
            },
            n,
        );
        let res = f.fx.hypot(f.fy);
        assert!(res <= 0.3 * n * (1.0 + 1e-12), "resultant {res} > mu N");
        assert!(res >= last - 1e-9, "monotone in the creepage");
        last = res;
    }
    assert!(
        (last - 0.3 * n).abs() < 1e-9 * n,
        "saturated at mu N: {last}"
    );
    // Polach too stays below mu N and matches the linear law at small creepage
    let pol = creep::forces(CreepLaw::Polach, &p, &xi, n);
    assert!((pol.fx / lin.fx - 1.0).abs() < 1e-2, "{pol:?} {lin:?}");
    let big = creep::forces(
        CreepLaw::Polach,
        &p,
        &Creepages {
            xi_x: 0.05,
            xi_y: 0.0,
            spin: 0.0,
        },
        n,
    );
    assert!(big.fx.abs() <= 0.3 * n && big.fx.abs() > 0.9 * 0.3 * n);
}

#[test]
fn creep_force_derivatives_equal_finite_differences() {
    let p = patch();
    for law in [CreepLaw::Linear, CreepLaw::ShenHedrickElkins] {
        for (xi, n) in [
            (
                Creepages {
                    xi_x: 1e-4,
                    xi_y: -3e-4,
                    spin: 0.05,
                },
                60e3,
            ),
            (
                Creepages {
                    xi_x: 2e-3,
                    xi_y: 1e-3,
                    spin: -0.3,
                },
                90e3,
            ),
            (
                Creepages {
                    xi_x: 0.02,
                    xi_y: 0.01,
                    spin: 0.1,
                },
                90e3,
            ), // saturated
        ] {
            let f = creep::forces(law, &p, &xi, n);
            let x = [xi.xi_x, xi.xi_y, xi.spin, n];
            for j in 0..4 {
                let h = 1e-6 * x[j].abs().max(1e-7);
                let (mut a, mut b) = (x, x);
                a[j] += h;
                b[j] -= h;
                let fa = creep::forces(
                    law,
                    &p,
                    &Creepages {
                        xi_x: a[0],
                        xi_y: a[1],
                        spin: a[2],
                    },
                    a[3],
                );
                let fb = creep::forces(
                    law,
                    &p,
                    &Creepages {
                        xi_x: b[0],
                        xi_y: b[1],
                        spin: b[2],
                    },
                    b[3],
                );
                let fd = [
                    (fa.fx - fb.fx) / (2.0 * h),
                    (fa.fy - fb.fy) / (2.0 * h),
                    (fa.mz - fb.mz) / (2.0 * h),
                ];
                for i in 0..3 {
                    let tol = 1e-5 * f.jac.row(i).abs().max().max(fd[i].abs()).max(1e-9);
                    assert!(
                        (f.jac[(i, j)] - fd[i]).abs() <= tol,
                        "{law:?} d{i}/d{j}: {} vs {}",
                        f.jac[(i, j)],
                        fd[i]
                    );
                }
            }
        }
    }
}

#[test]
fn creepages_of_a_centred_wheelset_rolling_freely_vanish() {
    let k = WheelKinematics {
        speed: 20.0,
        r0: 0.425,
        radius: 0.425,
        contact_angle: 0.0,
        side: 1.0,
        vx: 0.0,
        vy: 0.0,
        yaw: 0.0,
        yaw_rate: 0.0,
        curvature: 0.0,
        contact_y: 0.75,
    };
    let c = k.creepages();
    assert_eq!((c.xi_x, c.xi_y, c.spin), (0.0, 0.0, 0.0));
    // a larger rolling radius on the left rolls it faster than the axle's speed: negative creepage
    let c = WheelKinematics { radius: 0.426, ..k }.creepages();
    assert!((c.xi_x + 0.001 / 0.425).abs() < 1e-12);
    // mirror: the same contact angle on the right gives the opposite spin
    let l = WheelKinematics {
        contact_angle: 0.05,
        ..k
    }
    .creepages();
    let r = WheelKinematics {
        contact_angle: 0.05,
        side: -1.0,
        ..k
    }
    .creepages();
    assert!((l.spin + r.spin).abs() < 1e-15 && l.spin != 0.0);
}

// ---------------------------------------------------------------------------------------------------------
// profiles and the contact table
// ---------------------------------------------------------------------------------------------------------

/// A pure cone of half-angle gamma: radius r0 - gamma y (y outwards from the taping line).
fn cone(gamma: f64) -> Profile {
    let pts: Vec<(f64, f64)> = (0..=1300)
        .map(|i| {
            let y = -0.070 + 1e-4 * i as f64;
            (y, -gamma * y)
        })
        .collect();
    Profile::from_points(&pts, "cone").unwrap()
}

/// A knife-edge rail: a crown of radius 2 mm on steep flanks, 20 mm deep.
fn knife_edge() -> Profile {
    let mut pts = Vec::new();
    for i in -40..=40 {
        let y = 0.05e-3 * i as f64;
        let r = 2e-3;
        pts.push((y, r - (r * r - y * y).max(0.0).sqrt()));
    }
    pts.insert(0, (-3e-3, 0.020));
    pts.push((3e-3, 0.020));
    Profile::from_points(&pts, "knife edge").unwrap()
}

#[test]
fn pure_cones_on_knife_edge_rails() {
    let gamma = 0.05;
    let o = TableOptions {
        r0: 0.46,
        y_max: 0.006,
        y_step: 2e-4,
        ..TableOptions::default()
    };
    let t = table::generate(&cone(gamma), &knife_edge(), &o).unwrap();
    // rolling radius difference 2 gamma y to first order. Exactly, for rigid cones on knife edges, the roll
    // phi = Delta r / (2 b0) moves each contact by r phi across its cone: Delta r = 2 gamma (y + r phi), so
    // Delta r = 2 gamma y / (1 - gamma r / b0), 3 % more for these cones
    let c0 = &t.rows[t.rows.len() / 2];
    let (r_c, b0) = (c0.left.radius, c0.left.y);
    let gamma_eff = gamma / (1.0 - gamma * r_c / b0);
    for r in &t.rows {
        let dr = r.left.radius - r.right.radius;
        assert!(
            (dr - 2.0 * gamma_eff * r.y).abs() <= 2e-3 * 2.0 * gamma * 0.006,
            "y {} mm: dr {dr:e}",
            r.y * 1e3
        );
        assert!(
            (dr - 2.0 * gamma * r.y).abs() <= 0.04 * 2.0 * gamma * r.y.abs() + 1e-12,
            "first order: y {} mm",
            r.y * 1e3
        );
        assert!(
            (r.left.angle - gamma - r.roll).abs() < 1e-3
                && (r.right.angle - gamma + r.roll).abs() < 1e-3,
            "{:?}",
            r.left
        );
        assert!(
            (r.roll - dr / (2.0 * b0)).abs() < 5e-3 * dr.abs().max(1e-9) / b0 + 1e-9,
            "roll {} vs {}",
            r.roll,
            dr / (2.0 * b0)
        );
    }
    // equivalent conicity gamma (gamma_eff with the roll coupling) at every amplitude
    let dr = DeltaR::new(t.delta_r()).unwrap();
    for amp in [1e-3, 3e-3, 5e-3] {
        let c = dr.equivalent_conicity(amp).unwrap();
        assert!((c - gamma_eff).abs() < 2e-3 * gamma, "amplitude {amp}: {c}");
        assert!((c - gamma).abs() < 0.04 * gamma);
    }
    // Klingel: the kinematic oscillation y'' = -Delta r(y) / (2 r b0) has wavelength 2 pi sqrt(r b0 / gamma)
    let (mut y, mut v, mut x) = (1e-3, 0.0, 0.0);
    let h = 0.01;
    let mut crossings = Vec::new();
    let acc = |y: f64| -> f64 {
        let i = t.interpolate(y).unwrap();
        -(i.left.radius.0 - i.right.radius.0) / (2.0 * r_c * b0)
    };
    while x < 200.0 {
        // RK4 in distance
        let (k1y, k1v) = (v, acc(y));
        let (k2y, k2v) = (v + 0.5 * h * k1v, acc(y + 0.5 * h * k1y));
        let (k3y, k3v) = (v + 0.5 * h * k2v, acc(y + 0.5 * h * k2y));
        let (k4y, k4v) = (v + h * k3v, acc(y + h * k3y));
        let yn = y + h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if y > 0.0 && yn <= 0.0 {
            crossings.push(x + h * y / (y - yn));
        }
        y = yn;
        x += h;
    }
    let lambda = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let klingel = 2.0 * std::f64::consts::PI * (r_c * b0 / gamma_eff).sqrt();
    assert!(
        (lambda - klingel).abs() < 2e-3 * klingel,
        "wavelength {lambda} m, Klingel {klingel} m"
    );
}

#[test]
fn table_for_positive_shift_mirrors_negative_shift() {
    let t = table::generate(&default_wheel(), &default_rail(), &TableOptions::default()).unwrap();
    let n = t.rows.len();
    for k in 0..n {
        let (p, m) = (&t.rows[k], &t.rows[n - 1 - k]);
        assert!((p.y + m.y).abs() < 1e-12);
        assert!((p.roll + m.roll).abs() < 1e-9, "roll at {}", p.y);
        assert!((p.z - m.z).abs() < 1e-9);
        assert!((p.left.radius - m.right.radius).abs() < 1e-9);
        assert!((p.left.angle - m.right.angle).abs() < 1e-9);
        assert!((p.left.y + m.right.y).abs() < 1e-9);
    }
    // the range reaches flange contact on both sides: contact angles beyond 1 rad (57 deg)
    let max_left = t.rows.iter().map(|r| r.left.angle).fold(0.0, f64::max);
    let max_right = t.rows.iter().map(|r| r.right.angle).fold(0.0, f64::max);
    assert!(max_left > 1.0 && max_right > 1.0, "{max_left} {max_right}");
    // centred: equal radii
    let c = &t.rows[n / 2];
    assert!((c.left.radius - c.right.radius).abs() < 1e-12);
}

#[test]
fn table_round_trips_through_its_file() {
    let t = table::generate(
        &default_wheel(),
        &default_rail(),
        &TableOptions {
            y_step: 5e-4,
            ..TableOptions::default()
        },
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("threepiece-table-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("table.csv");
    t.write(&path).unwrap();
    let back = ContactTable::read(&path).unwrap();
    assert_eq!(back.rows.len(), t.rows.len());
    for (a, b) in t.rows.iter().zip(&back.rows) {
        assert!((a.left.radius - b.left.radius).abs() < 1e-12 && a.roll == b.roll);
        assert_eq!(a.left2.is_some(), b.left2.is_some());
    }
    // interpolation: continuous first derivative across a node, exact at the nodes, error outside
    let y = t.rows[7].y;
    let (lo, hi) = (
        back.interpolate(y - 1e-9).unwrap(),
        back.interpolate(y + 1e-9).unwrap(),
    );
    assert!((lo.left.radius.1 - hi.left.radius.1).abs() < 1e-5 * lo.left.radius.1.abs().max(1e-6));
    assert!((back.interpolate(y).unwrap().left.radius.0 - t.rows[7].left.radius).abs() < 1e-12);
    assert!(matches!(
        back.interpolate(0.02),
        Err(TableError::OutOfRange { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn analytic_s1002_agrees_with_the_shipped_file() {
    let file = default_wheel();
    let mut worst: f64 = 0.0;
    for (&y, &z) in file.y.iter().zip(&file.z) {
        if y > -0.0695 && y < 0.0595 {
            worst = worst.max((profile::s1002_z(y * 1e3) * 1e-3 - z).abs());
        }
    }
    // the benchmark file is a digitisation of the same standard: within 0.01 mm
    assert!(worst < 1e-5, "largest difference {:.4} mm", worst * 1e3);
    // the analytic profile gives (nearly) the same contact table
    let o = TableOptions {
        y_step: 1e-3,
        ..TableOptions::default()
    };
    let a = table::generate(&profile::s1002(1e-4), &default_rail(), &o).unwrap();
    let b = table::generate(&file, &default_rail(), &o).unwrap();
    for (ra, rb) in a.rows.iter().zip(&b.rows) {
        assert!(
            (ra.left.radius - rb.left.radius).abs() < 0.05e-3,
            "y {}: {} vs {}",
            ra.y,
            ra.left.radius,
            rb.left.radius
        );
    }
}

#[test]
fn bad_profiles_get_clear_errors() {
    // a file that cannot be parsed
    let err = profile::parse_simpack("point.begin\n1.0 abc\npoint.end\n", "bad.prr").unwrap_err();
    assert!(matches!(err, ProfileError::Parse { line: 2, .. }), "{err}");
    assert!(err.to_string().contains("bad.prr") && err.to_string().contains("abc"));
    // no point block
    assert!(profile::parse_simpack("header.begin\nheader.end\n", "empty.prw").is_err());
    // not single valued: an outline that folds back
    let err = Profile::from_points(
        &[(0.0, 0.0), (0.01, 0.001), (0.005, 0.002), (0.02, 0.0)],
        "fold",
    )
    .unwrap_err();
    assert!(err.to_string().contains("not single-valued"), "{err}");
    // a missing file
    let err = profile::read_profile(Path::new("/no/such/wheel.prw")).unwrap_err();
    assert!(err.to_string().contains("/no/such/wheel.prw"));
    // profiles that never touch: a rail far narrower than the gauge places them apart
    let o = TableOptions {
        gauge: 2.0,
        ..TableOptions::default()
    };
    let err = table::generate(&default_wheel(), &default_rail(), &o).unwrap_err();
    assert!(matches!(err, TableError::NoFit { .. }), "{err}");
    // an amplitude the data cannot reach
    let dr = DeltaR::new(vec![(-0.005, -0.0005), (0.0, 0.0), (0.005, 0.0005)]).unwrap();
    assert!(dr.equivalent_conicity(0.007).is_err());
}

#[test]
fn two_column_and_uic60_true_profiles_read() {
    let pts =
        profile::parse_two_column("# y z in mm\ny,z\n-1.0, 2.0\n0.0 0.0\n1.0\t2.0\n", "x.txt")
            .unwrap();
    assert_eq!(pts, vec![(-1.0, 2.0), (0.0, 0.0), (1.0, 2.0)]);
    let p = profile::read_profile(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/profiles/uic60_true.prr"
    )))
    .unwrap();
    // vertical sides collapse to their top point; UIC60 head 72 mm wide
    assert!(
        (p.y[p.y.len() - 1] - p.y[0] - 0.0809).abs() < 2e-3,
        "{} .. {}",
        p.y[0],
        p.y[p.y.len() - 1]
    );
}

/// A rail undercut at its gauge corner (the outline runs down the face, back under the head and out again) is read
/// as the surface a wheel can reach from above: at every lateral position the highest point of the outline, and the
/// undercut points are reported as dropped; the same outline as a wheel keeps the lowest points. Outlines that do not
/// fold back are unchanged.
#[test]
fn folded_outlines_keep_the_reachable_envelope() {
    use threepiece::contact::profile::ProfileKind;
    // z downwards: head top at 0, gauge face from y = -30 mm going down to 10 mm, undercut back to y = -28 mm at 14 mm,
    // then out to y = -34 mm at 20 mm
    let pts_mm = [
        (-34.0, 20.0),
        (-28.0, 14.0),
        (-30.0, 10.0),
        (-30.0, 5.0),
        (-25.0, 0.5),
        (0.0, 0.0),
        (25.0, 0.5),
        (30.0, 10.0),
    ];
    let pts: Vec<(f64, f64)> = pts_mm.iter().map(|(y, z)| (y * 1e-3, z * 1e-3)).collect();
    assert!(Profile::from_points(&pts, "undercut").is_err());
    let (p, rep) = Profile::from_outline(&pts, "undercut.prr", ProfileKind::Rail).unwrap();
    let rep = rep.expect("reported");
    // the undercut point (-28, 14) and the face's point (-30, 10) lie below the reachable surface: dropped
    assert_eq!(rep.dropped, 2, "{rep:?}");
    assert!((rep.y_range.0 + 0.030).abs() < 1e-12 && (rep.y_range.1 + 0.028).abs() < 1e-12);
    // the envelope: the smallest z of every segment over each y
    for k in 0..=600 {
        let y = -0.034 + k as f64 * 1e-4 + 3e-6; // off the vertices, where the envelope jumps
        let mut zmin = f64::INFINITY;
        for w in pts.windows(2) {
            let ((y0, z0), (y1, z1)) = (w[0], w[1]);
            let (lo, hi) = (y0.min(y1), y0.max(y1));
            if y >= lo && y <= hi && (y1 - y0).abs() > 1e-12 {
                zmin = zmin.min(z0 + (y - y0) / (y1 - y0) * (z1 - z0));
            }
        }
        if let Some(z) = p.z_at(y) {
            assert!(
                (z - zmin).abs() < 1e-9,
                "y {y}: envelope {z}, outline minimum {zmin}"
            );
        }
    }
    // a wheel sees the other side
    let (w, _) = Profile::from_outline(&pts, "undercut.prw", ProfileKind::Wheel).unwrap();
    assert!(w.z_at(-0.029).unwrap() > p.z_at(-0.029).unwrap());
    // a single-valued outline is not touched
    let (d, rep) = Profile::from_outline(
        &[(0.0, 0.0), (0.01, 0.001), (0.02, 0.0)],
        "ok.prr",
        ProfileKind::Rail,
    )
    .unwrap();
    assert!(rep.is_none() && d.y.len() == 3);
    // the measured high rail of the North American set, undercut at its gauge corner, now reads
    let p = profile::read_profile(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/profiles/north-american/site_b_hr.prr"
    )))
    .unwrap();
    assert!(p.y.len() > 400);
}

/// One profile pair written as MiniProf (`.whl`, `.ban`; both header styles) and read back gives the contact table
/// of the same pair read from SIMPACK files: the readers' axes agree (wheel `y = X, z = Y`; rail `y = -X, z = -Y`).
#[test]
fn miniprof_and_simpack_give_the_same_contact_table() {
    let (w, r) = (default_wheel(), default_rail());
    let fmt = |x: f64| format!("{:.9}", x * 1e3);
    // key=value style with ColumnDef and extra columns
    let mut whl = String::from("MPTypeNo=101\nColumnDef=A,X,Y,C\n");
    whl.push_str(&format!("XYPoints={}\n", w.y.len()));
    for (y, z) in w.y.iter().zip(&w.z) {
        whl.push_str(&format!("0.0,{},{},1.0\n", fmt(*y), fmt(*z)));
    }
    // the legacy fixed block, two columns
    let mut ban =
        String::from("#MINIRAILPROF\nrail.ban\nMINIPROF 2020\n\" 0.0 0.0 0.0\n(Sd/Sh/qR)\n\n");
    for (y, z) in r.y.iter().zip(&r.z).rev() {
        ban.push_str(&format!("{} {}\n", fmt(-*y), fmt(-*z)));
    }
    let wm = profile::parse_miniprof(&whl, "w.whl").unwrap();
    let rm = profile::parse_miniprof(&ban, "r.ban").unwrap();
    for (a, b) in wm.y.iter().zip(&w.y).chain(wm.z.iter().zip(&w.z)) {
        assert!((a - b).abs() < 1e-12);
    }
    let o = TableOptions::default();
    let (ta, tb) = (
        table::generate(&w, &r, &o).unwrap(),
        table::generate(&wm, &rm, &o).unwrap(),
    );
    assert_eq!(ta.rows.len(), tb.rows.len());
    for (a, b) in ta.rows.iter().zip(&tb.rows) {
        for (x, y) in [
            (a.z, b.z),
            (a.roll, b.roll),
            (a.left.radius, b.left.radius),
            (a.right.angle, b.right.angle),
            (a.left.y, b.left.y),
        ] {
            // the files carry 1e-12 m (9 decimals of mm): the table agrees to far below a micrometre
            assert!((x - y).abs() < 1e-7, "shift {}: {x} against {y}", a.y);
        }
    }
    // a truncated file and a point block with a bad line are refused by name and line
    let cut = whl.replacen(
        &format!("XYPoints={}", w.y.len()),
        &format!("XYPoints={}", w.y.len() + 5),
        1,
    );
    let err = profile::parse_miniprof(&cut, "cut.whl")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cut.whl") && err.contains("truncated"),
        "{err}"
    );
    let bad = format!("{ban}1.0 abc\n");
    let err = profile::parse_miniprof(&bad, "bad.ban")
        .unwrap_err()
        .to_string();
    assert!(err.contains("bad.ban") && err.contains("line"), "{err}");
    // the shipped MiniProf files read, both header styles
    for f in [
        "avg_wheel.whl",
        "Car7216_0001r.whl",
        "whl_left_iter288.whl",
        "avg_HR.BAN",
        "rail_left_iter795.ban",
    ] {
        let p = profile::read_profile(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("data/profiles/north-american")
                .join(f),
        )
        .unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(p.y.len() > 100, "{f}");
    }
}

/// EN 15302's regression about the oscillation's own centre: a cone pair whose rolling line is off the centre
/// (Delta r = 2 gamma (y - y0)) gives gamma at every amplitude; an odd Delta r with a step of 2s at the centre gives
/// the closed form gamma + 2 s / (pi y^) (the first sine harmonic of the step); the mirrored function
/// (-Delta r(-y), the same wheelset seen from the other side) gives the same conicity; a motion the data cannot
/// hold is unreachable.
#[test]
fn equivalent_conicity_about_the_oscillation_centre() {
    let (gamma, y0) = (0.15, 2.5e-3);
    let cone: Vec<(f64, f64)> = (-100..=100)
        .map(|k| {
            let y = k as f64 * 1e-4;
            (y, 2.0 * gamma * (y - y0))
        })
        .collect();
    let dr = DeltaR::new(cone).unwrap();
    for amp in [0.5e-3, 2e-3, 5e-3, 7e-3] {
        let c = dr.equivalent_conicity(amp).unwrap();
        assert!(
            (c - gamma).abs() < 1e-6 * gamma,
            "cone with offset at {amp}: {c}"
        );
        assert!((dr.centre(amp).unwrap() - y0).abs() < 1e-9);
    }
    // about y = 0 the old regression gave gamma too for the slope, but the centre matters as soon as Delta r bends:
    // a cone-then-flange function offset by y0 and its mirror image
    let (s, step_fn) = (2e-4, |y: f64| 2.0 * gamma * y + 2e-4 * y.signum());
    let pts: Vec<(f64, f64)> = (-400..=400)
        .map(|k| {
            let y = (k as f64 + 0.5) * 2.5e-5;
            (y, step_fn(y))
        })
        .collect();
    let dr = DeltaR::new(pts.clone()).unwrap();
    for amp in [1e-3, 3e-3, 6e-3] {
        let c = dr.equivalent_conicity(amp).unwrap();
        let exact = gamma + 2.0 * s / (std::f64::consts::PI * amp);
        assert!(
            (c - exact).abs() < 2e-3 * exact,
            "step at {amp}: {c} against {exact}"
        );
    }
    // an asymmetric function (a flange on one side only, shifted) and its mirror image
    let asym = |y: f64| {
        2.0 * 0.05 * (y - 1e-3)
            + if y > 3e-3 {
                40.0 * (y - 3e-3).powi(2)
            } else {
                0.0
            }
    };
    let a: Vec<(f64, f64)> = (-100..=100)
        .map(|k| (k as f64 * 1e-4, asym(k as f64 * 1e-4)))
        .collect();
    let m: Vec<(f64, f64)> = a.iter().map(|&(y, d)| (-y, -d)).collect();
    let (da, dm) = (DeltaR::new(a).unwrap(), DeltaR::new(m).unwrap());
    for amp in [1e-3, 2e-3, 4e-3] {
        let (ca, cm) = (
            da.equivalent_conicity(amp).unwrap(),
            dm.equivalent_conicity(amp).unwrap(),
        );
        assert!((ca - cm).abs() < 1e-9, "mirror at {amp}: {ca} against {cm}");
        assert!((da.centre(amp).unwrap() + dm.centre(amp).unwrap()).abs() < 1e-9);
    }
    // the centre moves away from the flange as the amplitude grows, and the regression about y = 0 would differ
    assert!(da.centre(4e-3).unwrap() < da.centre(1e-3).unwrap());
    // a constant Delta r (a wheel diameter difference on cylinders) has no centre: unreachable
    let flat = DeltaR::new((-10..=10).map(|k| (k as f64 * 1e-3, 1e-4)).collect()).unwrap();
    assert!(flat.equivalent_conicity(2e-3).is_err());
}

/// Every shipped profile parses by name, with the kind its catalogue entry states, and the catalogue command lists
/// each with its source and licence.
#[test]
fn shipped_profiles_parse_and_are_listed() {
    for s in threepiece::contact::SHIPPED {
        let p = s.profile().unwrap_or_else(|e| panic!("{}: {e}", s.name));
        assert!(p.y.len() > 100, "{}", s.name);
        assert_eq!(
            profile::ProfileKind::from_name(s.file),
            Some(s.kind),
            "{}",
            s.name
        );
        assert!(!s.source.is_empty() && s.licence.contains("Apache"));
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_threepiece"))
        .arg("profiles")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        text.lines().next(),
        Some("name,kind,file,source,licence,description")
    );
    assert_eq!(text.lines().count(), threepiece::contact::SHIPPED.len() + 1);
}

/// A yawed wheelset: the cone-and-cylinder pair (a steep cone, as a flange, on a rail head that is a cylinder of
/// radius R across the track). The contact sits ahead of the wheel's centre by the flange lead
/// x = r sin(theta) cos(psi), tan(theta) = tan(gamma) tan(psi) (closed form); the contact angle is the slope of the
/// cylinder where the contact lies on it (tangency, found independently by the gap search: the cylinder's slope at
/// its lateral position, from the table's placement of the rail by its gauge point); the rows at zero yaw are the
/// table without yaw, and the two wheels' leads are mirror images.
#[test]
fn flange_lead_of_a_yawed_cone_on_a_cylinder() {
    let gamma: f64 = 0.6; // a 31 deg cone: flange-like
    let big_r = 0.05; // rail head radius
    let rail: Vec<(f64, f64)> = (-300..=300)
        .map(|i| {
            let y = 1e-4 * i as f64;
            (y, big_r - (big_r * big_r - y * y).sqrt())
        })
        .collect();
    let rail = Profile::from_points(&rail, "cylinder").unwrap();
    let depth = 0.002;
    let o = TableOptions {
        r0: 0.45,
        y_max: 0.0,
        y_step: 1e-4,
        gauge_depth: depth,
        ..TableOptions::default()
    };
    let t0 = table::generate(&cone(gamma), &rail, &o).unwrap();
    for psi in [0.01f64, 0.02, 0.04] {
        let yt = table::generate_yaw(&cone(gamma), &rail, &o, &[-psi, 0.0, psi]).unwrap();
        assert_eq!(yt.tables[1], t0, "zero yaw is the table without yaw");
        let row = &yt.tables[2].rows[0];
        let p = row.left;
        let th = (gamma * psi.tan()).atan();
        let lead = p.radius * th.sin() * psi.cos();
        assert!(
            (p.x - lead).abs() < 1e-3 * lead,
            "psi {psi}: flange lead {} mm, closed form {} mm",
            p.x * 1e3,
            lead * 1e3
        );
        assert!(
            (row.right.x + p.x).abs() < 1e-12,
            "mirror image on the other wheel"
        );
        assert!(
            (yt.tables[0].rows[0].left.x + p.x).abs() < 1e-9,
            "negative yaw: the lead reverses"
        );
        // tangency: the crown stands sqrt(R^2 - (R - depth)^2) outside the gauge point, which is at gauge/2
        let crown = o.gauge / 2.0 + (big_r * big_r - (big_r - depth).powi(2)).sqrt();
        let yp = p.y - crown;
        let slope = (-yp / (big_r * big_r - yp * yp).sqrt()).atan();
        eprintln!(
            "psi {psi}: x {:.3} mm, angle {:.4}, cylinder slope {:.4}, at {:.2} mm from the crown",
            p.x * 1e3,
            p.angle,
            slope,
            yp * 1e3
        );
        assert!(
            (p.angle - slope).abs() < 2e-3,
            "psi {psi}: contact angle {} against the cylinder's slope {slope} at its contact",
            p.angle
        );
    }
}
