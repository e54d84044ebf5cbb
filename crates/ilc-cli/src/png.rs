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
