//! Print what reconstruct chooses for a recording: `cargo run --release --example debug_reconstruct -- REC.csv RIG.toml`.
use frictionid::identify::reconstruct::reconstruct;
use frictionid::io::rig::{load_recording, read_rig};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let rig = read_rig(std::path::Path::new(&a[2])).unwrap();
    let rec = load_recording(std::path::Path::new(&a[1]), &rig).unwrap();
    let fs = 1.0 / rec.dt;
    let nf = frictionid::signal::spectrum::noise_floor(&rec.x, fs);
    println!("noise floor x: {nf:?}");
    let y: Vec<f64> = rec.phi.iter().map(|p| p * rig.rig.r).collect();
    println!("noise floor y: {:?}", frictionid::signal::spectrum::noise_floor(&y, fs));
    match reconstruct(&rec, &rig) {
        Ok(s) => {
            println!("{:?}", s.info);
            println!("sticks {}: {:?}", s.sticks.len(), &s.sticks[..s.sticks.len().min(5)]);
        }
        Err(e) => println!("{e}"),
    }
}
