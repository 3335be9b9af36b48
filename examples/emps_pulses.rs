//! The synthetic EMPS pulses recording (`fixtures/emps/emps_pulses.csv`): the EMPS
//! controller and the first 10 s of its reference around the model of
//! `fixtures/emps/pulses_model.toml`, with force pulses the controller does not make
//! added after its saturation (as the benchmark's pulses data set has them): 40 N for
//! 50 ms every 2 s, alternating in sign. Written with the EMPS columns (`qm` read at the
//! encoder's 5e-8 m step, `qg`, `vir` the total drive in volts) and `pulse` [N], which
//! `fixtures/emps/emps_pulses_rig.toml` maps as the `added` channel.
//!
//! ```sh
//! cargo run --release --example emps_pulses   # (fixtures/make.sh runs it)
//! ```

use frictionid::io::model_file::read_model;
use frictionid::io::rig::{read_any_rig, AnyRig};
use frictionid::model::Model;
use frictionid::sim::{self, driven::Loop};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let Model::DrivenMass(model) = read_model(&root.join("fixtures/emps/pulses_model.toml"))?.model else {
        return Err("pulses_model.toml is not a driven mass".into());
    };
    let AnyRig::DrivenMass(rig) = read_any_rig(&root.join("fixtures/emps/emps_pulses_rig.toml"))? else {
        return Err("emps_pulses_rig.toml is not a driven-mass rig".into());
    };
    let table = frictionid::io::read_table(&root.join("fixtures/emps/emps_estimation.csv"))?;
    let (dt, n) = (1e-3, 10_000);
    let qg = &table.column("qg").map_err(frictionid::Error::Input)?[..n];
    let pulses: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            let k = (t / 2.0).floor();
            match (t - 2.0 * k < 0.05 && k >= 1.0, k as i64 % 2 == 0) {
                (true, true) => 40.0,
                (true, false) => -40.0,
                _ => 0.0,
            }
        })
        .collect();
    let gain = rig.channels.u.scale;
    let lp = Loop::of_rig(&rig, qg, Some(&pulses), 0.0, dt).ok_or("the rig file has no controller")?;
    let run = sim::simulate_closed_loop(&model, &lp, 0.0, 0.0, &frictionid::identify::sim_settings())
        .map_err(|e| e.to_string())?;
    let step = 5e-8;
    let mut csv = String::from("t,qm,qg,vir,pulse\n");
    for i in 0..n {
        let q = (run.q[i] / step).round() * step;
        csv.push_str(&format!("{},{q},{},{},{}\n", i as f64 * dt, qg[i], run.u[i] / gain, pulses[i]));
    }
    let out = root.join("fixtures/emps/emps_pulses.csv");
    frictionid::io::write_atomic(&out, csv.as_bytes())?;
    println!("wrote {}", out.display());
    Ok(())
}
