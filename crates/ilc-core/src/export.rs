//! Writers for the two formats MATLAB and NumPy users load without a parser of their own:
//! MATLAB level-5 MAT-files (`load` in MATLAB, `scipy.io.loadmat`) and NumPy `.npz` archives
//! (`numpy.load`).
//!
//! Both are short public specifications (MathWorks' "MAT-File Format", level 5; NumPy's NEP 1
//! for `.npy`, and PKWARE's APPNOTE for the zip container), written here without compression
//! so that a file is a pure function of its values: the same run exports the same bytes. The
//! crates that write them pull either a C compressor (zip's default features) or a clock
//! stamped into the header.

use std::fmt;

/// A MATLAB value.
#[derive(Debug, Clone, PartialEq)]
pub enum MatValue {
    /// A `rows × cols` double matrix, column-major.
    Double {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// `rows · cols` values, column by column.
        data: Vec<f64>,
    },
    /// A `rows × cols` logical (boolean) matrix, column-major: MATLAB's `true`/`false`.
    Logical {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// `rows · cols` values, column by column.
        data: Vec<bool>,
    },
    /// A character row vector.
    Char(String),
    /// A `1 × n` struct array; every element has the same fields, in order.
    Struct {
        /// Field names (valid MATLAB identifiers, at most 63 characters).
        fields: Vec<String>,
        /// One entry per element: a value per field.
        elements: Vec<Vec<MatValue>>,
    },
}

impl MatValue {
    /// A scalar.
    pub fn scalar(v: f64) -> Self {
        Self::Double {
            rows: 1,
            cols: 1,
            data: vec![v],
        }
    }

    /// A logical scalar (`islogical` is true in MATLAB and Octave).
    pub fn logical(v: bool) -> Self {
        Self::Logical {
            rows: 1,
            cols: 1,
            data: vec![v],
        }
    }

    /// A column vector (`n × 1`, as MATLAB users hold a signal).
    pub fn column(v: &[f64]) -> Self {
        Self::Double {
            rows: v.len(),
            cols: 1,
            data: v.to_vec(),
        }
    }

    /// A 1 × 1 struct of `(field, value)` pairs.
    pub fn record(pairs: Vec<(String, MatValue)>) -> Self {
        let (fields, values) = pairs.into_iter().unzip();
        Self::Struct {
            fields,
            elements: vec![values],
        }
    }
}

/// A value that cannot be written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportError(pub String);

impl fmt::Display for ExportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ExportError {}

/// `name` as a MATLAB identifier: letters, digits and `_`, starting with a letter, at most 63
/// characters (others become `_`; a leading digit or `_` gets an `x` before it).
pub fn mat_name(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' })
        .collect();
    if !s.starts_with(|c: char| c.is_ascii_alphabetic()) {
        s.insert(0, 'x');
    }
    s.truncate(63);
    s
}

const MI_INT8: u32 = 1;
const MI_UINT8: u32 = 2;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_DOUBLE: u32 = 9;
const MI_MATRIX: u32 = 14;
const MX_STRUCT: u32 = 2;
const MX_CHAR: u32 = 4;
const MX_DOUBLE: u32 = 6;
const MX_UINT8: u32 = 9;
/// Array flag: the array is logical (its class is uint8).
const MF_LOGICAL: u32 = 0x0200;
const FIELD_LEN: usize = 64;

/// One data element. Up to 4 bytes go in the "small data element" form (the byte count in the
/// tag's upper half, the data in its second word), as MATLAB writes them: MATLAB's and
/// Octave's readers require that form for a struct's field-name length, which the long form
/// (an 8-byte tag, then the data padded to 8) makes unreadable to them (SciPy accepts both).
fn element(out: &mut Vec<u8>, kind: u32, data: &[u8]) {
    if data.len() <= 4 {
        out.extend_from_slice(&(kind | ((data.len() as u32) << 16)).to_le_bytes());
        let mut word = [0u8; 4];
        word[..data.len()].copy_from_slice(data);
        out.extend_from_slice(&word);
        return;
    }
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    out.resize(out.len().next_multiple_of(8), 0);
}

/// `rows × cols` holds `len` values, or the error naming `name`.
fn check_dims(name: &str, rows: usize, cols: usize, len: usize) -> Result<(), ExportError> {
    if rows.checked_mul(cols) != Some(len) {
        return Err(ExportError(format!(
            "`{name}`: {rows} × {cols} matrix with {len} values"
        )));
    }
    Ok(())
}

fn matrix(name: &str, v: &MatValue) -> Result<Vec<u8>, ExportError> {
    let mut body = Vec::new();
    let (class, dims): (u32, [usize; 2]) = match v {
        MatValue::Double { rows, cols, data } => {
            check_dims(name, *rows, *cols, data.len())?;
            (MX_DOUBLE, [*rows, *cols])
        }
        MatValue::Logical { rows, cols, data } => {
            check_dims(name, *rows, *cols, data.len())?;
            (MX_UINT8 | MF_LOGICAL, [*rows, *cols])
        }
        MatValue::Char(s) => (MX_CHAR, [1, s.encode_utf16().count()]),
        MatValue::Struct { elements, .. } => (MX_STRUCT, [1, elements.len()]),
    };
    let mut flags = Vec::with_capacity(8);
    flags.extend_from_slice(&class.to_le_bytes());
    flags.extend_from_slice(&0u32.to_le_bytes());
    element(&mut body, MI_UINT32, &flags);
    let mut d = Vec::with_capacity(8);
    for n in dims {
        let n = i32::try_from(n).map_err(|_| ExportError(format!("`{name}`: dimension {n} too large")))?;
        d.extend_from_slice(&n.to_le_bytes());
    }
    element(&mut body, MI_INT32, &d);
    element(&mut body, MI_INT8, name.as_bytes());
    match v {
        MatValue::Double { data, .. } => {
            let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
            element(&mut body, MI_DOUBLE, &bytes);
        }
        MatValue::Logical { data, .. } => {
            let bytes: Vec<u8> = data.iter().map(|&b| u8::from(b)).collect();
            element(&mut body, MI_UINT8, &bytes);
        }
        MatValue::Char(s) => {
            let bytes: Vec<u8> = s.encode_utf16().flat_map(|c| c.to_le_bytes()).collect();
            element(&mut body, MI_UINT16, &bytes);
        }
        MatValue::Struct { fields, elements } => {
            element(&mut body, MI_INT32, &(FIELD_LEN as i32).to_le_bytes());
            let mut names = Vec::with_capacity(fields.len() * FIELD_LEN);
            for f in fields {
                if f.is_empty() || f.len() >= FIELD_LEN || mat_name(f) != *f {
                    return Err(ExportError(format!("`{name}`: `{f}` is not a MATLAB field name")));
                }
                let mut b = f.as_bytes().to_vec();
                b.resize(FIELD_LEN, 0);
                names.extend(b);
            }
            element(&mut body, MI_INT8, &names);
            for (i, values) in elements.iter().enumerate() {
                if values.len() != fields.len() {
                    return Err(ExportError(format!(
                        "`{name}`({}): {} values for {} fields",
                        i + 1,
                        values.len(),
                        fields.len()
                    )));
                }
                for (f, value) in fields.iter().zip(values) {
                    // Fields are nameless matrices inside their struct.
                    body.extend(matrix("", value).map_err(|e| ExportError(format!("{name}.{f}: {e}")))?);
                }
            }
        }
    }
    let mut out = Vec::with_capacity(body.len() + 8);
    element(&mut out, MI_MATRIX, &body);
    Ok(out)
}

/// A level-5 MAT-file holding `vars` (name, value) — the bytes of the file. `description`
/// goes into the 116-byte text header (truncated).
pub fn mat_file(description: &str, vars: &[(String, MatValue)]) -> Result<Vec<u8>, ExportError> {
    let mut text = format!("MATLAB 5.0 MAT-file, {description}").into_bytes();
    text.truncate(116);
    text.resize(116, b' ');
    let mut out = text;
    out.extend_from_slice(&[0u8; 8]); // no subsystem data
    out.extend_from_slice(&0x0100u16.to_le_bytes());
    out.extend_from_slice(b"IM"); // little-endian
    for (name, v) in vars {
        if mat_name(name) != *name {
            return Err(ExportError(format!("`{name}` is not a MATLAB variable name")));
        }
        out.extend(matrix(name, v)?);
    }
    Ok(out)
}

/// A NumPy array for an `.npz`.
#[derive(Debug, Clone, PartialEq)]
pub enum NpyArray {
    /// A 1-D float64 array.
    F64(Vec<f64>),
    /// A 1-D int64 array (iteration numbers: integers in NumPy and pandas, not floats).
    I64(Vec<i64>),
    /// A 0-d unicode string (dtype `<U`), e.g. JSON metadata: loads without pickle.
    Text(String),
    /// A 0-d float64: NumPy hands it back as a scalar array that computes as a number.
    F64Scalar(f64),
    /// A 0-d int64 (a seed, a sample count).
    I64Scalar(i64),
}

/// One `.npy` file (format 1.0).
pub fn npy(a: &NpyArray) -> Vec<u8> {
    let (descr, shape, data): (String, String, Vec<u8>) = match a {
        NpyArray::F64(v) => (
            "<f8".into(),
            format!("({},)", v.len()),
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ),
        NpyArray::I64(v) => (
            "<i8".into(),
            format!("({},)", v.len()),
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ),
        NpyArray::F64Scalar(x) => ("<f8".into(), "()".into(), x.to_le_bytes().to_vec()),
        NpyArray::I64Scalar(x) => ("<i8".into(), "()".into(), x.to_le_bytes().to_vec()),
        NpyArray::Text(s) => {
            let n = s.chars().count().max(1);
            let mut d: Vec<u8> = s.chars().flat_map(|c| (c as u32).to_le_bytes()).collect();
            d.resize(4 * n, 0);
            (format!("<U{n}"), "()".into(), d)
        }
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header, padded with spaces to 64 and ended by \n.
    let total = (10 + header.len() + 1).next_multiple_of(64);
    while 10 + header.len() + 1 < total {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(data);
    out
}

/// An `.npz` (a zip of `NAME.npy` files, stored) holding `arrays` — the bytes of the file.
pub fn npz(arrays: &[(String, NpyArray)]) -> Result<Vec<u8>, ExportError> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, a) in arrays {
        let file = format!("{name}.npy");
        let data = npy(a);
        let too_big = |what: &str| ExportError(format!("{file}: {what} past the 4 GiB of a zip without zip64"));
        let size = u32::try_from(data.len()).map_err(|_| too_big("size"))?;
        let offset = u32::try_from(out.len()).map_err(|_| too_big("offset"))?;
        let crc = crc32fast::hash(&data);
        let name_len = u16::try_from(file.len()).map_err(|_| ExportError(format!("{file}: name too long")))?;
        // Local header: version 2.0, no flags, stored, time/date 0 (1980-01-01: no clock).
        let common = |v: &mut Vec<u8>| {
            v.extend_from_slice(&20u16.to_le_bytes());
            v.extend_from_slice(&0u16.to_le_bytes());
            v.extend_from_slice(&0u16.to_le_bytes());
            v.extend_from_slice(&0u16.to_le_bytes());
            v.extend_from_slice(&0x21u16.to_le_bytes());
            v.extend_from_slice(&crc.to_le_bytes());
            v.extend_from_slice(&size.to_le_bytes());
            v.extend_from_slice(&size.to_le_bytes());
            v.extend_from_slice(&name_len.to_le_bytes());
            v.extend_from_slice(&0u16.to_le_bytes());
        };
        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        common(&mut out);
        out.extend_from_slice(file.as_bytes());
        out.extend(data);
        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        central.extend_from_slice(&20u16.to_le_bytes()); // made by
        common(&mut central);
        central.extend_from_slice(&[0u8; 6]); // comment length, disk, internal attributes
        central.extend_from_slice(&0u32.to_le_bytes()); // external attributes
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(file.as_bytes());
    }
    let count = u16::try_from(arrays.len()).map_err(|_| ExportError("more than 65535 arrays".into()))?;
    let dir_offset = u32::try_from(out.len()).map_err(|_| ExportError("archive past 4 GiB".into()))?;
    let dir_size = central.len() as u32;
    out.extend(central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&[0u8; 4]);
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&dir_size.to_le_bytes());
    out.extend_from_slice(&dir_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_become_matlab_identifiers() {
        assert_eq!(mat_name("theta_m1"), "theta_m1");
        assert_eq!(mat_name("1st axis"), "x1st_axis");
        assert_eq!(mat_name(&"a".repeat(80)).len(), 63);
    }

    #[test]
    fn a_mat_file_has_the_level_5_header_and_aligned_elements() {
        let v = MatValue::record(vec![
            ("x".into(), MatValue::column(&[1.0, 2.0, 3.0])),
            ("unit".into(), MatValue::Char("µm".into())),
        ]);
        let f = mat_file("test", &[("s".into(), v)]).unwrap();
        assert_eq!(&f[..26], b"MATLAB 5.0 MAT-file, test ");
        assert_eq!(&f[124..128], &[0x00, 0x01, b'I', b'M']);
        assert_eq!((f.len() - 128) % 8, 0);
        // The first element is a matrix whose size covers the rest of the file.
        assert_eq!(u32::from_le_bytes(f[128..132].try_into().unwrap()), MI_MATRIX);
        assert_eq!(
            u32::from_le_bytes(f[132..136].try_into().unwrap()) as usize,
            f.len() - 136
        );
        assert!(mat_file("t", &[("bad name".into(), MatValue::scalar(1.0))]).is_err());
        let bad = MatValue::Double {
            rows: 2,
            cols: 2,
            data: vec![1.0],
        };
        assert!(mat_file("t", &[("m".into(), bad)]).is_err());
    }

    #[test]
    fn short_elements_use_the_small_data_element_form() {
        // A struct's field-name length (4 bytes) is one 8-byte small element: type 5 (int32)
        // in the low half of the tag, byte count 4 in the high half, the value 64 after it.
        let f = mat_file(
            "t",
            &[("s".into(), MatValue::record(vec![("x".into(), MatValue::scalar(1.0))]))],
        )
        .unwrap();
        let small = [5u8, 0, 4, 0, 64, 0, 0, 0];
        assert!(f.windows(8).any(|w| w == small), "no small field-name-length element");
        // A one-letter name is a small int8 element too: type 1, 1 byte, 's'.
        assert!(f.windows(8).any(|w| w == [1, 0, 1, 0, b's', 0, 0, 0]));
        assert_eq!((f.len() - 128) % 8, 0);
        // A logical scalar: class uint8 (9) with the logical flag (0x0200), data as uint8.
        let l = mat_file("t", &[("b".into(), MatValue::logical(true))]).unwrap();
        assert!(
            l.windows(16)
                .any(|w| w == [6, 0, 0, 0, 8, 0, 0, 0, 9, 2, 0, 0, 0, 0, 0, 0])
        );
        assert!(l.windows(8).any(|w| w == [2, 0, 1, 0, 1, 0, 0, 0]));
    }

    #[test]
    fn an_npy_header_is_padded_to_64_bytes() {
        let b = npy(&NpyArray::F64(vec![1.5, -2.0]));
        let len = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + len) % 64, 0);
        assert_eq!(b.len(), 10 + len + 16);
        assert_eq!(&b[10 + len..10 + len + 8], &1.5f64.to_le_bytes());
        let t = npy(&NpyArray::Text("µ".into()));
        assert!(String::from_utf8_lossy(&t).contains("'descr': '<U1'"));
    }

    #[test]
    fn an_npz_names_every_array_once_in_its_directory() {
        let z = npz(&[
            ("a".into(), NpyArray::F64(vec![1.0])),
            ("b/c".into(), NpyArray::Text("{}".into())),
        ])
        .unwrap();
        let end = z.len() - 22;
        assert_eq!(u32::from_le_bytes(z[end..end + 4].try_into().unwrap()), 0x0605_4b50);
        assert_eq!(u16::from_le_bytes([z[end + 10], z[end + 11]]), 2);
        let text = String::from_utf8_lossy(&z);
        assert_eq!(text.matches("b/c.npy").count(), 2); // local header and directory
    }
}
