//! Estimators of the controlled variable for estimation-based ILC, behind
//! [`ilc_core::Estimator`] so a case switches estimator by configuration.
//!
//! - [`ComplementaryFilter`]: the paper's `ẑ = G yc + (1 − G) ya` (eq. 10).
//! - [`ToolKalman`]: per axis, a Kalman filter or (default) RTS smoother fusing `yc` and the
//!   accelerometer with a bias state.
//! - [`KinematicEkf`]: an extended Kalman filter / smoother fusing the joints through any
//!   robot's `Kinematics` with the accelerometer.
//! - [`kalman`]: the generic linear Kalman filter and RTS smoother underneath (Joseph-form
//!   scalar updates, NaN = missing), matching pykalman to rounding, at fixed sizes;
//! - [`gaussian`]: the same at any size, with time-varying matrices, a full `R`, a control
//!   input and the log-likelihood.

mod axes;
mod complementary;
mod ekf;
pub mod gaussian;
pub mod kalman;
mod tool_kalman;

pub use axes::{AxisChannels, filled};
pub use complementary::{ComplementaryFilter, detrend_quadratic, double_integral, tune_cutoff};
pub use ekf::{EkfChannels, EkfParams, KinematicEkf};
pub use tool_kalman::{AxisMode, KalmanAxis, ToolKalman, ToolKalmanParams};
