//! Wheel/rail contact: profiles, the contact table (the paper's WRKIN), equivalent conicity, Hertz's normal contact
//! (paper eqs. 14-15) and the tangential creep forces (Kalker, Shen-Hedrick-Elkins, Polach).
//!
//! Conventions: track frame y to the left, z up; a wheelset's lateral shift is positive to the left; contact angles
//! are positive when the contact normal leans towards the track centre (on either wheel); profiles are in SIMPACK's
//! own axes (y to the field side, z downwards). SI units inside; the CLI and the table file use mm where their
//! names say so.

pub mod conicity;
pub mod creep;
pub mod hertz;
pub mod profile;
pub mod table;
pub mod wheel;

/// The shipped default pair: S1002 wheel and UIC60 rail of the Manchester contact benchmark (data/profiles, with
/// its licence notice). The rail file is already inclined (1:40).
pub const DEFAULT_WHEEL: &str = include_str!("../../data/profiles/MBench_S1002_v3.prw");
pub const DEFAULT_RAIL: &str = include_str!("../../data/profiles/MBench_UIC60_v3.prr");
pub const UIC60_TRUE: &str = include_str!("../../data/profiles/uic60_true.prr");

/// The upright UIC60 rail (no inclination in the file; CONTACT's testbank `uic60_true.prr`).
pub fn uic60_true_rail() -> profile::Profile {
    profile::parse_simpack(UIC60_TRUE, "data/profiles/uic60_true.prr")
        .expect("shipped rail profile is valid")
}

/// The default wheel profile (S1002, Manchester benchmark file).
pub fn default_wheel() -> profile::Profile {
    profile::parse_simpack(DEFAULT_WHEEL, "data/profiles/MBench_S1002_v3.prw")
        .expect("shipped wheel profile is valid")
}

/// The default rail profile (UIC60 inclined 1:40, Manchester benchmark file).
pub fn default_rail() -> profile::Profile {
    profile::parse_simpack(DEFAULT_RAIL, "data/profiles/MBench_UIC60_v3.prr")
        .expect("shipped rail profile is valid")
}

/// A profile shipped with threepiece, usable by name wherever a profile file is asked for.
#[derive(Debug, Clone, Copy)]
pub struct Shipped {
    pub name: &'static str,
    /// the file under data/profiles (its extension gives the format and the kind)
    pub file: &'static str,
    pub kind: profile::ProfileKind,
    pub description: &'static str,
    pub source: &'static str,
    pub licence: &'static str,
    text: &'static str,
}

impl Shipped {
    /// The profile, parsed (the shipped files are checked by a test).
    pub fn profile(&self) -> Result<profile::Profile, profile::ProfileError> {
        match profile::ProfileFormat::from_name(self.file) {
            profile::ProfileFormat::MiniProf => profile::parse_miniprof(self.text, self.file),
            // every shipped file is SIMPACK or MiniProf
            _ => profile::parse_simpack(self.text, self.file),
        }
    }
}

const CONTACT: &str = "CONTACT (E.A.H. Vollebregt, Vtech CMCC), open-source version";
const APACHE: &str = "Apache-2.0 (data/profiles/north-american/LICENSE-Apache-2.0.md)";

macro_rules! shipped {
    ($name:expr, $file:expr, $kind:ident, $desc:expr, $src:expr, $lic:expr) => {
        Shipped {
            name: $name,
            file: concat!("data/profiles/", $file),
            kind: profile::ProfileKind::$kind,
            description: $desc,
            source: $src,
            licence: $lic,
            text: include_str!(concat!("../../data/profiles/", $file)),
        }
    };
}

/// Every shipped profile (`threepiece profiles`). The North American set needs that gauging: gauge 1435.1 mm at
/// 15.875 mm below the rail top, back-to-back 1347.4 mm, flange back at y = 0 of the wheel profile (its README).
pub const SHIPPED: &[Shipped] = &[
    shipped!(
        "s1002",
        "MBench_S1002_v3.prw",
        Wheel,
        "S1002 wheel, Manchester contact benchmark (r0 460 mm, flange back at -70 mm)",
        "Manchester benchmark via CONTACT examples/",
        "Apache-2.0 (data/profiles/README.md)"
    ),
    shipped!(
        "uic60",
        "MBench_UIC60_v3.prr",
        Rail,
        "UIC60 rail, Manchester contact benchmark, inclined 1:40 in the file",
        "Manchester benchmark via CONTACT examples/",
        "Apache-2.0 (data/profiles/README.md)"
    ),
    shipped!(
        "uic60-true",
        "uic60_true.prr",
        Rail,
        "UIC60 rail, upright (vertical sides): give --rail-inclination",
        "CONTACT testbank/profiles/",
        "Apache-2.0 (data/profiles/README.md)"
    ),
    shipped!(
        "na-worn-high-mileage",
        "north-american/worn_high_mileage.prw",
        Wheel,
        "measured hollow-worn high-mileage wheel, North American heavy haul (r0 444 mm)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-site-b-hr",
        "north-american/site_b_hr.prr",
        Rail,
        "measured high rail, site B of the same railway (undercut at the gauge corner)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-avg-wheel",
        "north-american/avg_wheel.whl",
        Wheel,
        "averaged freight wheel (MiniProf, 1994; r0 419.1 mm)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-avg-hr",
        "north-american/avg_HR.BAN",
        Rail,
        "averaged high rail (MiniProf)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-avg-lr",
        "north-american/avg_low2.ban",
        Rail,
        "averaged low rail (MiniProf)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-car7216",
        "north-american/Car7216_0001r.whl",
        Wheel,
        "measured freight-car wheel (MiniProf legacy block; r0 431.8 mm)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-car7358",
        "north-american/Car7358_0001r.whl",
        Wheel,
        "measured freight-car wheel (MiniProf legacy block; r0 431.8 mm)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-wear288-wheel",
        "north-american/whl_left_iter288.whl",
        Wheel,
        "wheel after 288 iterations of a wear computation (r0 457.2 mm)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-wear288-rail",
        "north-american/rail_left_iter288.ban",
        Rail,
        "rail after 288 iterations of a wear computation",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-wear795-wheel",
        "north-american/whl_left_iter795.whl",
        Wheel,
        "wheel after 795 iterations of a wear computation (r0 457.2 mm)",
        CONTACT,
        APACHE
    ),
    shipped!(
        "na-wear795-rail",
        "north-american/rail_left_iter795.ban",
        Rail,
        "rail after 795 iterations of a wear computation",
        CONTACT,
        APACHE
    ),
];

/// A shipped profile by name.
pub fn shipped(name: &str) -> Option<&'static Shipped> {
    SHIPPED.iter().find(|s| s.name == name)
}

/// A profile by name or file: `s1002-analytic` (the EN 13715 definition, sampled every 0.1 mm), a shipped profile
/// by name ([`SHIPPED`]), else a profile file ([`profile::read_profile`]).
pub fn load_profile(name: &str) -> Result<profile::Profile, profile::ProfileError> {
    if name == "s1002-analytic" {
        return Ok(profile::s1002(1e-4));
    }
    if let Some(s) = shipped(name) {
        return s.profile();
    }
    profile::read_profile(std::path::Path::new(name))
}
