use frictionid::model::*;
use frictionid::sim::*;
fn main() {
    let mf = read_model(std::path::Path::new("fixtures/models/paper.toml")).unwrap();
    let Model::Belt(m) = mf.model.clone() else {
        panic!()
    };
    let t = frictionid::io::read_table(std::path::Path::new("fixtures/scipy/switching_paper.csv"))
        .unwrap();
    let r = t.column("t").unwrap();
    for rtol in [1e-14, 3e-15, 1e-15] {
        let run = BeltRun {
            v_b: 0.06,
            t0: 0.0,
            duration: 400.0,
            rate: None,
            initial: Default::default(),
        };
        let tr =
            simulate_belt(&m, &run, &Settings::new().with_rtol(rtol).unwrap(), |_| {}).unwrap();
        print!("{rtol:e}:");
        for (k, s) in tr.switches.iter().take(22).enumerate() {
            print!(" {:.1e}", s.t - r[k]);
        }
        println!();
    }
}
