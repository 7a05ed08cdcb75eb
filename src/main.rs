use neolung::scenario::Scenario;
use neolung::simulation::{simulate, SimConfig};
fn main() {
    for s in Scenario::ALL {
        let mut best = 1e9f64;
        for _ in 0..50 {
        let sim = simulate(s, &s.params(), &SimConfig::default()).unwrap();
        best = best.min(sim.wall_seconds);
        }
        println!("{s}: best {:.3e}", best);
    }
}
