//! PNG and PDF from a [`Figure`], with the embedded DejaVu Sans: the same glyphs on every
//! machine, none needing font packages. PDF text stays text (selectable, subset-embedded).

use crate::{Figure, Format};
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

fn tree(svg: &str, name: &Path) -> Result<usvg::Tree, String> {
    usvg::Tree::from_str(svg, options()).map_err(|e| format!("{}: {e}", name.display()))
}

/// PNG bytes of `svg` at twice its size.
pub fn png_bytes(svg: &str, name: &Path) -> Result<Vec<u8>, String> {
    let tree = tree(svg, name)?;
    let size = tree.size().to_int_size().scale_by(2.0).ok_or("plot too large")?;
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height()).ok_or("plot of zero size")?;
    resvg::render(&tree, tiny_skia::Transform::from_scale(2.0, 2.0), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| format!("{}: {e}", name.display()))
}

/// PDF bytes of `figure`'s print layout: a page [`Figure::print_width`] wide.
pub fn pdf_bytes(figure: &Figure, name: &Path) -> Result<Vec<u8>, String> {
    let tree = tree(&figure.to_print_svg(), name)?;
    let page = svg2pdf::PageOptions {
        dpi: crate::PRINT_PX_PER_INCH as f32,
    };
    svg2pdf::to_pdf(&tree, svg2pdf::ConversionOptions::default(), page).map_err(|e| format!("{}: {e}", name.display()))
}

/// Renders the SVG file `svg_file` to a PNG beside it (same name, `.png`).
pub fn render(svg_file: &Path) -> Result<PathBuf, String> {
    let text = std::fs::read_to_string(svg_file).map_err(|e| format!("{}: {e}", svg_file.display()))?;
    let png = svg_file.with_extension("png");
    let bytes = png_bytes(&text, svg_file)?;
    ilc_core::folder::write_atomic(&png, &bytes).map_err(|e| e.to_string())?;
    Ok(png)
}

/// Writes `figure` as `stem.{ext}` for each of `formats` (atomically, one file each); the
/// files written.
pub fn write(figure: &Figure, stem: &Path, formats: &[Format]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::with_capacity(formats.len());
    let mut svg = None;
    for f in formats {
        let path = stem.with_extension(f.extension());
        let bytes = match f {
            Format::Svg => svg.get_or_insert_with(|| figure.to_svg()).clone().into_bytes(),
            Format::Png => png_bytes(svg.get_or_insert_with(|| figure.to_svg()), &path)?,
            Format::Pdf => pdf_bytes(figure, &path)?,
        };
        ilc_core::folder::write_atomic(&path, &bytes).map_err(|e| e.to_string())?;
        out.push(path);
    }
    Ok(out)
}

/// [`write()`] for each figure, on as many threads as the machine has cores (a run's figures
/// are independent; rendering them is most of what `ilc run` does after the run). The first
/// error, if any.
pub fn write_all(figures: &[(PathBuf, Figure)], formats: &[Format]) -> Result<Vec<PathBuf>, String> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(figures.len().max(1));
    let chunk = figures.len().div_ceil(threads).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = figures
            .chunks(chunk)
            .map(|part| {
                s.spawn(move || {
                    part.iter()
                        .map(|(stem, fig)| write(fig, stem, formats))
                        .collect::<Result<Vec<_>, _>>()
                })
            })
            .collect();
        let mut out = Vec::with_capacity(figures.len() * formats.len());
        for h in handles {
            out.extend(
                h.join()
                    .map_err(|_| "a figure renderer panicked".to_owned())??
                    .into_iter()
                    .flatten(),
            );
        }
        Ok(out)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Line, Panel};

    #[test]
    fn a_pdf_is_a_one_column_page_with_the_font_embedded() {
        let p = Panel::new("a panel", "time (s)", "error (µm)").line(Line::new(
            "k = 0",
            vec![0.0, 1.0, 2.0],
            vec![1.0, -1.0, 0.5],
        ));
        let fig = Figure::new("gantry-tau · case1: error", 1, (800.0, 400.0), vec![p]);
        let pdf = pdf_bytes(&fig, Path::new("t.pdf")).unwrap();
        assert!(pdf.starts_with(b"%PDF-"));
        let text = String::from_utf8_lossy(&pdf);
        // 3.5 in = 252 pt wide.
        let media = text.split("/MediaBox [").nth(1).unwrap();
        let nums: Vec<f64> = media
            .split(']')
            .next()
            .unwrap()
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        assert!((nums[2] - nums[0] - 252.0).abs() < 0.5, "{nums:?}");
        assert!(
            text.contains("/FontFile2") && text.contains("DejaVuSans"),
            "no embedded TrueType font"
        );
        let dir = tempfile::tempdir().unwrap();
        let files = write_all(&[(dir.path().join("f"), fig)], &[Format::Svg, Format::Png, Format::Pdf]).unwrap();
        assert_eq!(files.len(), 3);
        assert!(files.iter().all(|f| f.metadata().unwrap().len() > 500));
    }
}
