//! Diagnostic: runs a case to a distance and prints every coordinate of the final state.
//! `cargo run --release --example state_at -- CASE DISTANCE_M`
use threepiece::integrate::{integrate, Options};
use threepiece::layout::{state_name, N_DOF};
use threepiece::scenario::Scenario;
use threepiece::simulate::{default_table, system_config};
use threepiece::system::System;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = Scenario::load(&a[1]).unwrap();
    let dist: f64 = a[2].parse().unwrap();
    let table = default_table(sc.params.get("wheelset.wheel_radius").unwrap()).unwrap();
    let (mut sys, mut x) = System::new(system_config(&sc, sc.adapter_pairs[0], &table)).unwrap();
    let r = integrate(
        &mut sys,
        &mut x,
        0.0,
        dist / sc.speed,
        1.0,
        &Options::default(),
        |_, _, _| {},
    );
    println!("{:?}", r.map(|s| s.steps).map_err(|e| e.to_string()));
    for i in 0..N_DOF {
        println!("{:24} {:12.6e} {:12.6e}", state_name(i), x[i], x[N_DOF + i]);
    }
}
