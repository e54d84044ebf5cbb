//! The figures of `ilc`, for every robot: panels of lines in a grid, written as SVG, with what
//! makes a figure usable in a paper decided here once rather than by each caller —
//!
//! - log axes label 1-2-5 within each decade when they span fewer than three (the paper's
//!   Fig. 9: 2, 5, 10, 20, 50, 100), decades beyond, always three labels or more;
//! - equal aspect where both axes are the same quantity ([`Panel::equal_aspect`]: a path);
//! - the legend where it hides no drawn point, outside the plot area when no corner is free;
//! - iterations coloured light to dark ([`iteration_color`]): the last one is the strongest;
//! - a path's start and direction ([`Line::start`], the paper's Fig. 6);
//! - phase axes at multiples of 45° / 90° ([`Panel::degrees_y`]);
//! - human channel symbols from code names ([`channel_label`]: `theta_m1` → `θm1`).
//!
//! Hand-written SVG rather than a plotting crate: plotters (the well-kept Rust choice) draws
//! what it is told but leaves each of the rules above to the caller, and its text and legend
//! layout cannot be measured by a test; here every element a test or a reader measures
//! carries a class (`panel`, `data`, `level`, `legend`, `tick x` / `tick y` with the value in
//! `data-v`). With the `render` feature, [`render`] writes PNG (resvg) and PDF (svg2pdf, fonts
//! embedded) sized for a one-column (3.5 in) or two-column (7 in) figure.

mod axis;
mod color;
mod figure;
mod format;
mod geometry;
#[cfg(feature = "render")]
pub mod render;
mod text;

pub use axis::{Scale, Ticks};
pub use color::{PALETTE, iteration_color, iteration_width, luminance, ramp};
pub use figure::{Band, Figure, Line, PRINT_PX_PER_INCH, Panel, PrintWidth, line_plot};
pub use format::Format;
pub use text::{channel_label, escape};
