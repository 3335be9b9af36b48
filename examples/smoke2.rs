use frictionid::model::*;
use frictionid::sim::*;
fn main() {
    let mf = read_model(std::path::Path::new("fixtures/models/si_pos.toml")).unwrap();
    let Model::Belt(mut m) = mf.model.clone() else {
        panic!()
    };
    for mu0 in [1.1, 3.0, 6.0, 10.0] {
        m.friction.mu0 = mu0;
        let run = BeltRun {
            v_b: 0.13,
            t0: 0.0,
            duration: 10.0,
            rate: Some(1000.0),
            initial: Default::default(),
        };
        let tr =
            simulate_belt(&m, &run, &Settings::new().with_rtol(1e-11).unwrap(), |_| {}).unwrap();
        let phimin = tr.phi.iter().cloned().fold(1e9, f64::min);
        let phimax = tr.phi.iter().cloned().fold(-1e9, f64::max);
        let fmin = tr.f.iter().map(|f| f.abs()).fold(1e9, f64::min);
        println!(
            "mu0 {mu0} phi [{phimin}, {phimax}] |F|min {fmin} sw {}",
            tr.switches.len()
        );
    }
}
