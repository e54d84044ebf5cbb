//! The three cases on the flexible link: ILC on the estimated tip position ends with a clearly
//! lower tip error than ILC on the motor angle (the Gantry-Tau's lesson on another robot), the
//! measured tip is best, and every design passed eq. 8 on independent data.

use flexible_link::cases::run_cases;
use ilc_core::StopReason;
use ilc_core::report::table3;

#[test]
fn estimated_tip_beats_motor_angle_ilc() {
    let dir = tempfile::tempdir().unwrap();
    let outcomes = run_cases(dir.path(), 1).unwrap();
    let t3: Vec<f64> = outcomes.iter().map(|c| table3(&c.result.records)["y"]).collect();
    for c in &outcomes {
        let name = c.spec.controlled.case();
        assert_eq!(c.result.stop, StopReason::Completed, "{name}");
        let s = c.design.stability;
        assert!(
            s.satisfied && s.max_magnitude < 0.95,
            "{name}: eq. 8 {}",
            s.max_magnitude
        );
        assert!(dir.path().join(name).join("report.json").exists());
    }
    assert!(
        t3[1] < 0.7 * t3[0],
        "estimated tip {} % vs motor angle {} %",
        t3[1],
        t3[0]
    );
    assert!(t3[2] < t3[1], "measured tip {} % vs estimated {} %", t3[2], t3[1]);
}
