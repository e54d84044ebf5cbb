use flexible_link::*;
use ilc::core::*;
fn main() {
    for (damp, steps, segs) in [(true, 4, 10), (false, 4, 10), (true, 4, 5)] {
        let mut chain = Chain::default_chain();
        if !damp { for b in chain.bodies.iter_mut() { b.damping = 0.0; } }
        chain.settings.internal_steps = steps;
        if segs < 10 { let n = chain.bodies.len(); chain.bodies.truncate(n - (10 - segs)); }
        let mut sim = FlexibleLinkSim::new(chain, 1);
        let r = path::default_path(1.0, 0.004);
        let cmd = TrialCommand { iteration: 0, input: r.select(&["y"]).unwrap().zeros_like(), reference: r, injection: InjectionPoint::ToolReference };
        let t = std::time::Instant::now();
        let _ = sim.run_trial(&cmd).unwrap();
        println!("damp {damp} steps {steps} segs {segs}: trial {:?}", t.elapsed());
    }
}
