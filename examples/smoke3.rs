use frictionid::model::*;
use frictionid::sim::*;
fn main() {
    let model = DrivenModel {
        rig: DrivenRig { big_m: 2.0 },
        friction: DrivenFriction {
            fc: 10.0,
            fv: 5.0,
            offset: 0.0,
        },
        effects: DrivenEffects::default(),
    };
    let drive = driven::Drive::Sine(SineDrive {
        amplitude: 10.0 * (1.0 + 1e-6),
        frequency: 1.0,
        bias: 0.0,
    });
    let s = Settings::new()
        .with_rtol(1e-10)
        .unwrap()
        .with_max_steps(200)
        .unwrap();
    let r = simulate_driven(&model, drive, 0.0, 3.0, Some(100.0), 0.0, &s, |_| {});
    match r {
        Ok(t) => println!("{:?} {:?}", t.switches, t.stats),
        Err(e) => println!("{e}"),
    }
}
