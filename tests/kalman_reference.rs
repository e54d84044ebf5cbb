//! The Kalman filter and RTS smoother reproduce pykalman on the reference trial
//! (3 states, 2 measurements, 500 samples), means and covariances to 1e-9, with pykalman's
//! prior convention (x0, P0 are the prior of the first sample).

mod common;
use common::{load, mat_f64};
use ilc::estimate::kalman::{
    FilterOutput, LinearModel, SmootherOutput, filter, filter_into, smooth, smooth_into, smooth_owned,
};
use nalgebra::{SMatrix, SVector};

fn m<const R: usize, const C: usize>(v: &serde_json::Value) -> SMatrix<f64, R, C> {
    let rows = mat_f64(v);
    SMatrix::from_fn(|i, j| rows[i][j])
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

#[test]
fn filter_and_smoother_match_pykalman() {
    let d = load("kalman_rts.json");
    let r: SMatrix<f64, 2, 2> = m(&d["R"]);
    let model = LinearModel::<3, 2> {
        f: m(&d["F"]),
        h: m(&d["H"]),
        q: m(&d["Q"]),
        r: SVector::from([r[(0, 0)], r[(1, 1)]]),
        x0: SVector::from_iterator(common::vec_f64(&d["x0"])),
        p0: m(&d["P0"]),
    };
    assert_eq!(r[(0, 1)], 0.0, "the reference R is diagonal");
    model.validate().unwrap();
    let ys: Vec<SVector<f64, 2>> = mat_f64(&d["measurements"])
        .iter()
        .map(|y| SVector::from([y[0], y[1]]))
        .collect();
    assert_eq!(ys.len(), 500);

    let f = filter(&model, &ys).unwrap();
    let s = smooth(&model, &f).unwrap();
    // The same passes into buffers that held a longer and a different trial: the same bits.
    let (mut fb, mut sb) = (FilterOutput::default(), SmootherOutput::default());
    let longer: Vec<SVector<f64, 2>> = ys.iter().chain(&ys).map(|y| y * 2.0).collect();
    filter_into(&model, &longer, &mut fb).unwrap();
    smooth_into(&model, &fb, &mut sb).unwrap();
    filter_into(&model, &ys, &mut fb).unwrap();
    smooth_into(&model, &fb, &mut sb).unwrap();
    assert_eq!(fb, f, "filter_into into used buffers");
    assert_eq!(sb, s, "smooth_into into used buffers");
    assert_eq!(
        smooth_owned(&model, f.clone()).unwrap(),
        s,
        "smoothing in place over the filter's buffers"
    );
    for (name, ours, theirs) in [
        ("filtered", &f.mean, mat_f64(&d["filtered_mean"])),
        ("smoothed", &s.mean, mat_f64(&d["smoothed_mean"])),
    ] {
        for j in 0..3 {
            let scale = theirs.iter().map(|row| row[j].abs()).fold(0.0, f64::max);
            for (k, row) in theirs.iter().enumerate() {
                let e = rel(ours[k][j], row[j], scale);
                assert!(
                    e < 1e-9,
                    "{name} mean[{k}][{j}]: {} vs {} (rel {e:e})",
                    ours[k][j],
                    row[j]
                );
            }
        }
    }
    for (name, ours, theirs) in [
        ("filtered cov (last)", f.cov[499], m::<3, 3>(&d["filtered_cov_last"])),
        ("smoothed cov (first)", s.cov[0], m::<3, 3>(&d["smoothed_cov_first"])),
    ] {
        for i in 0..3 {
            for j in 0..3 {
                let scale = (theirs[(i, i)] * theirs[(j, j)]).sqrt();
                let e = rel(ours[(i, j)], theirs[(i, j)], scale);
                assert!(
                    e < 1e-9,
                    "{name}[{i},{j}]: {} vs {} (rel {e:e})",
                    ours[(i, j)],
                    theirs[(i, j)]
                );
            }
        }
    }
}
