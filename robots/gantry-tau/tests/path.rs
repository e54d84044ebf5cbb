//! Test paths: the default rectangle is closed, counter-clockwise, at rest at both ends, and
//! respects the programmed speed and acceleration; the circle has its radius; CSV paths are
//! validated with the line of each error.

use gantry_tau::path::{self, PathError, Profile};

#[test]
fn default_path_is_the_papers_rectangle() {
    let p = path::default_path();
    assert_eq!(p.len(), 1500);
    assert_eq!(p.sample_time_s(), 0.004);
    let (x, y) = (p.get("x").unwrap(), p.get("y").unwrap());
    let (xmin, xmax) = x.iter().fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let (ymin, ymax) = y.iter().fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    assert!((xmin - 1.362).abs() < 1e-12 && (xmax - 1.372).abs() < 1e-12);
    assert!((ymin + 0.884).abs() < 1e-12 && (ymax + 0.872).abs() < 1e-12);
    // Closed and at rest at start and end.
    assert_eq!((x[0], y[0]), (x[1499], y[1499]));
    assert_eq!((x[0], y[0]), (x[1], y[1]));
    // Speed ≤ 100 mm/s, acceleration ≤ 2 m/s² (finite differences, small margin).
    for i in 1..1499 {
        let v = ((x[i + 1] - x[i]).hypot(y[i + 1] - y[i])) / 0.004;
        assert!(v <= 0.1 + 1e-9, "speed {v} at {i}");
        let ax = (x[i + 1] - 2.0 * x[i] + x[i - 1]) / 0.004f64.powi(2);
        assert!(ax.abs() <= 2.0 + 1e-6, "accel {ax} at {i}");
    }
    // Counter-clockwise seen from +Z: positive signed area (shoelace over one traverse).
    let area: f64 = (0..1499).map(|i| x[i] * y[i + 1] - x[i + 1] * y[i]).sum::<f64>() / 2.0;
    assert!(area > 0.0);
}

#[test]
fn circle_has_its_radius() {
    let c = path::circle([1.367, -0.878], 0.005, 0.55, 2, &Profile::default()).unwrap();
    let (x, y) = (c.get("x").unwrap(), c.get("y").unwrap());
    assert!(
        x.iter()
            .zip(y)
            .all(|(a, b)| ((a - 1.367).hypot(b + 0.878) - 0.005).abs() < 1e-12)
    );
}

#[test]
fn a_motion_too_long_for_the_trial_is_refused() {
    let err = path::rectangle([1.362, -0.884], [1.372, -0.872], 0.55, 50, &Profile::default()).unwrap_err();
    assert!(matches!(err, PathError::TooLong { .. }), "{err}");
}

#[test]
fn csv_paths_are_validated_with_line_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("p.csv");
    std::fs::write(&f, "t_s,x,y,z\n0,1.367,-0.878,0.55\n0.004,1.368,-0.878,0.55\n").unwrap();
    let p = path::from_csv(&f, 0.004).unwrap();
    assert_eq!(p.len(), 2);
    std::fs::write(&f, "x,y\n1,2\n").unwrap();
    let err = path::from_csv(&f, 0.004).unwrap_err().to_string();
    assert!(err.contains("p.csv:1") && err.contains("x, y, z"), "{err}");
    std::fs::write(&f, "t_s,x,y,z\n0,1.367,-0.878,0.55\n0.005,1.368,-0.878,0.55\n").unwrap();
    let err = path::from_csv(&f, 0.004).unwrap_err().to_string();
    assert!(err.contains("p.csv:3") && err.contains("t_s"), "{err}");
    std::fs::write(&f, "x,y,z\n1.367,NaN,0.55\n").unwrap();
    let err = path::from_csv(&f, 0.004).unwrap_err().to_string();
    assert!(err.contains("p.csv:2") && err.contains("column y"), "{err}");
}
