//! SVG → PNG with an embedded font, so plots render on a machine without font packages.

use resvg::{tiny_skia, usvg};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn options() -> &'static usvg::Options<'static> {
    static OPTIONS: OnceLock<usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_font_data(FONT.to_vec());
        // The plots ask for `sans-serif`; only the embedded font is known.
        db.set_sans_serif_family("DejaVu Sans");
        usvg::Options {
            font_family: "DejaVu Sans".into(),
            fontdb: Arc::new(db),
            ..Default::default()
        }
    })
}

/// Renders `svg_file` to a PNG beside it (same name, `.png`), at twice the SVG's size.
pub fn render(svg_file: &Path) -> Result<PathBuf, String> {
    let text = std::fs::read_to_string(svg_file).map_err(|e| format!("{}: {e}", svg_file.display()))?;
    let tree = usvg::Tree::from_str(&text, options()).map_err(|e| format!("{}: {e}", svg_file.display()))?;
    let size = tree.size().to_int_size().scale_by(2.0).ok_or("plot too large")?;
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height()).ok_or("plot of zero size")?;
    resvg::render(&tree, tiny_skia::Transform::from_scale(2.0, 2.0), &mut pixmap.as_mut());
    let png = svg_file.with_extension("png");
    let bytes = pixmap.encode_png().map_err(|e| format!("{}: {e}", png.display()))?;
    ilc_core::folder::write_atomic(&png, &bytes).map_err(|e| e.to_string())?;
    Ok(png)
}

/// [`render`] for each of `svg_files`, on as many threads as the machine has cores (a run's
/// figures are independent; rendering them is most of what `ilc run` does after the run).
/// The first error, if any.
pub fn render_all(svg_files: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(svg_files.len().max(1));
    let chunk = svg_files.len().div_ceil(threads).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = svg_files
            .chunks(chunk)
            .map(|part| s.spawn(move || part.iter().map(|f| render(f)).collect::<Result<Vec<_>, _>>()))
            .collect();
        let mut out = Vec::with_capacity(svg_files.len());
        for h in handles {
            out.extend(h.join().map_err(|_| "a PNG renderer panicked".to_owned())??);
        }
        Ok(out)
    })
}
