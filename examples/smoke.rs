use frictionid::model::*;
use frictionid::sim::*;
fn main() {
    for name in ["si_pos", "si_neg", "paper"] {
        let mf = read_model(std::path::Path::new(&format!(
            "fixtures/models/{name}.toml"
        )))
        .unwrap();
        let Model::Belt(m) = &mf.model else { panic!() };
        let s = &mf.simulation;
        let run = BeltRun {
            v_b: s.v_b.unwrap(),
            t0: 0.0,
            duration: s.duration.unwrap(),
            rate: s.rate,
            initial: Default::default(),
        };
        for rtol in [1e-8, 1e-10, 1e-12] {
            let t = std::time::Instant::now();
            let tr =
                simulate_belt(m, &run, &Settings::new().with_rtol(rtol).unwrap(), |_| {}).unwrap();
            let n = tr.t.len() - 1;
            let res =
                (tr.energy[n] - tr.energy[0] - (tr.work_friction[n] - tr.work_dissipated[n])).abs();
            println!(
                "{name} rtol {rtol:e}: {:?} {:.3}s samples {} eres {res:e} W {:e}",
                tr.stats,
                t.elapsed().as_secs_f64(),
                tr.t.len(),
                tr.work_friction[n]
            );
            println!(
                "  first switches: {:?}",
                &tr.switches[..6.min(tr.switches.len())]
            );
        }
    }
}
