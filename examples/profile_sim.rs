//! A 600 s run of the SI rig at 1 kHz output, for profilers.
use frictionid::io::model_file::read_model;
use frictionid::model::*;
use frictionid::sim::*;
fn main() {
    let mf = read_model(std::path::Path::new("fixtures/models/si_pos.toml")).unwrap();
    let Model::Belt(m) = mf.model.clone() else { panic!() };
    let run =
        BeltRun { v_b: 0.13, t0: 0.0, duration: 600.0, rate: Some(1000.0), initial: Default::default() };
    for _ in 0..5 {
        let tr = simulate_belt(&m, &run, &Settings::new().with_rtol(3e-11).unwrap(), |_| {}).unwrap();
        std::hint::black_box(tr);
    }
}
