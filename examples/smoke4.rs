use frictionid::model::*;
use frictionid::sim::*;
fn main() {
    let mf = read_model(std::path::Path::new("fixtures/models/paper.toml")).unwrap();
    let Model::Belt(m) = mf.model.clone() else {
        panic!()
    };
    for rtol in [1e-10, 1e-12, 1e-13, 1e-14] {
        let run = BeltRun {
            v_b: 0.06,
            t0: 0.0,
            duration: 800.0,
            rate: None,
            initial: Default::default(),
        };
        let tr =
            simulate_belt(&m, &run, &Settings::new().with_rtol(rtol).unwrap(), |_| {}).unwrap();
        println!("{rtol:e}: n={} {:?}", tr.switches.len(), tr.stats);
        for s in tr.switches.iter().skip(38).take(14) {
            print!("({:.6},{}→{}) ", s.t, s.from, s.to);
        }
        println!();
    }
}
