//! `report.json` carries every field of the DESIGN.md contract with the documented meaning,
//! Table 3 is the mean of eq. 18 over iterations 5..=10, and per-iteration CSVs are written.

use ilc::core::report::{Report, RunLabels, SignalCsvWriter, table3, write_iterations_csv};
use ilc::core::*;
use ilc::dsp::TransferOperator;
use ilc::learn::{Criterion, QLearning};

#[test]
fn report_json_has_the_contract_fields() {
    let ts = 0.004;
    let n = 600;
    let x: Vec<f64> = (0..n).map(|i| 0.001 * (i as f64 * ts * 2.0).sin()).collect();
    let y: Vec<f64> = (0..n).map(|i| 0.001 * (i as f64 * ts * 2.0).cos() - 0.001).collect();
    let r = Signals::new(ts, vec![Channel::new("x", "m", x), Channel::new("y", "m", y)]).unwrap();
    let mut problem = Problem::tracking(r.clone(), InjectionPoint::ToolReference);
    problem.tool_reference = Some(r);
    let gm = TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap();
    let mut plant = LtiPlant::new(
        vec![gm.clone(), gm.clone()],
        vec![ChannelSpec::new("x", "m"), ChannelSpec::new("y", "m")],
        ts,
        1e-7,
        3,
    );
    let mut law = QLearning::p_type(0.9, 5, Some((2, 10.0)), 250.0).unwrap();
    let stability =
        Criterion::siso(law.q(), law.l(), &gm, &ilc::dsp::frequency_grid(2000, 250.0), 250.0).stability(0.95);
    let dir = tempfile::tempdir().unwrap();
    let mut writer = SignalCsvWriter::new(dir.path());
    let engine = Engine::new(problem.clone(), EngineConfig::default()).unwrap();
    let result = engine
        .run(
            &mut plant,
            &mut MeasuredChannels::same_names(["x", "y"]),
            &mut law,
            &mut writer,
        )
        .unwrap();
    let labels = RunLabels {
        robot: "lti".into(),
        case: "test".into(),
        estimator: "measured".into(),
        learning: law.name(),
        seed: 3,
    };
    let report = Report::new(labels, &problem, &result, Some(stability));
    let path = report.write(dir.path()).unwrap();
    write_iterations_csv(dir.path(), &result.records).unwrap();

    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for key in [
        "robot",
        "case",
        "estimator",
        "learning",
        "sample_time",
        "samples",
        "seed",
        "iterations",
        "table3",
        "stability",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["sample_time"], 0.004);
    assert_eq!(v["samples"], 600);
    let it0 = &v["iterations"][0];
    assert_eq!(it0["k"], 0);
    for key in [
        "tool_error_norm",
        "tool_error_percent",
        "motor_error_percent",
        "estimate_error_rms",
    ] {
        assert!(it0.get(key).is_some(), "iteration misses {key}");
    }
    assert_eq!(it0["tool_error_percent"]["x"], 100.0);
    assert!(v["stability"]["max_magnitude"].as_f64().unwrap() > 0.9);
    assert_eq!(v["stability"]["satisfied"], true);

    // Table 3 = mean of eq. 18 over k = 5..=10, recomputed by hand.
    let mean_x: f64 = result.records[5..=10]
        .iter()
        .map(|r| r.tool_error_percent["x"])
        .sum::<f64>()
        / 6.0;
    assert!((report.table3["x"] - mean_x).abs() < 1e-12);
    assert_eq!(table3(&result.records), report.table3);
    assert!(report.table3["y"] < 100.0);

    // The report reads back equal, and every iteration left its signals.
    assert_eq!(Report::load(&path).unwrap(), report);
    for k in 0..=10 {
        let csv = std::fs::read_to_string(dir.path().join(format!("signals/iter_{k}.csv"))).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(header.starts_with("t_s,r.x [m],r.y [m],u.x [m]"), "{header}");
        assert!(header.contains("truth.y [m]"));
        assert_eq!(csv.lines().count(), 601);
    }
    let iters = std::fs::read_to_string(dir.path().join("iterations.csv")).unwrap();
    assert_eq!(iters.lines().count(), 12);
}
