//! The receive → decide → send path allocates nothing per cycle: a trial's allocations on the
//! adapter's thread do not depend on its length. Counted by a counting global allocator
//! (`allocation-counter`, per thread, so the simulated controller's thread is not counted).

mod common;

use common::*;
use ilc_core::*;
use ilc_egm::*;

/// Allocations on this thread while the adapter runs one trial of `n` samples over UDP (with
/// 2 % loss each way and duplicates, so the loss and late-message paths run too).
fn allocations(n: usize) -> (u64, TrialData) {
    let mut cfg = config();
    cfg.max_lost = n;
    let mut plant = EgmPlant::new(cfg).unwrap();
    let faults = Faults {
        loss: 0.02,
        duplicate: 0.02,
        ..Faults::default()
    };
    let srv = server(&plant, n, faults);
    let cmd = command(n, 0.01);
    let mut data = None;
    let info = allocation_counter::measure(|| {
        data = Some(plant.run_trial(&cmd).unwrap());
    });
    drop(srv);
    (info.count_total, data.unwrap())
}

#[test]
fn a_trial_allocates_the_same_whatever_its_length() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (short, a) = allocations(200);
    let (long, b) = allocations(1000);
    println!(
        "allocations per trial: {short} (200 samples), {long} (1000 samples); lost {} and {}",
        a.diagnostics["egm_lost"], b.diagnostics["egm_lost"]
    );
    assert!(b.diagnostics["egm_lost"] > 0.0, "the loss path ran");
    assert_eq!(
        short, long,
        "800 more cycles must not allocate: {short} allocations at 200 samples, {long} at 1000"
    );
}
