//! The file formats a figure is written in.

/// A file format a figure can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Format {
    /// The SVG at screen size (what the report page inlines).
    Svg,
    /// A PNG of the screen layout at twice its size.
    Png,
    /// A vector PDF of the print layout ([`crate::Figure::to_print_svg`]), fonts embedded.
    Pdf,
}

impl Format {
    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Svg => "svg",
            Self::Png => "png",
            Self::Pdf => "pdf",
        }
    }

    /// What `ilc` writes unless told otherwise.
    pub const DEFAULT: [Format; 2] = [Format::Svg, Format::Png];

    /// Formats from a comma-separated list (`pdf,png,svg`), each once, in order; an error
    /// names what is not one.
    pub fn parse_list(s: &str) -> Result<Vec<Format>, String> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let f = match part.to_ascii_lowercase().as_str() {
                "svg" => Self::Svg,
                "png" => Self::Png,
                "pdf" => Self::Pdf,
                _ => return Err(format!("figure format {part:?}: expected svg, png or pdf")),
            };
            if !out.contains(&f) {
                out.push(f);
            }
        }
        if out.is_empty() {
            return Err("no figure format given: expected svg, png or pdf".into());
        }
        out.sort();
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_parse_from_a_list() {
        assert_eq!(
            Format::parse_list("pdf,png,svg"),
            Ok(vec![Format::Svg, Format::Png, Format::Pdf])
        );
        assert_eq!(Format::parse_list(" PDF "), Ok(vec![Format::Pdf]));
        assert!(Format::parse_list("pdf,eps").unwrap_err().contains("\"eps\""));
        assert!(Format::parse_list(",").is_err());
    }
}
