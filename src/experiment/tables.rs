//! The tables the experiments write: CSV files (serde rows through the
//! `csv` crate) and the Markdown tables of the summaries.
//!
//! The `csv` crate writes an `f64` with `ryu` (`2.0`, `1e-7`); the tables
//! print numbers as Rust's `Display` does (`2`, `0.0000001`) or at a fixed
//! precision, so their rows carry floats through [`display`], [`Fixed`] or
//! [`Sci`].

use std::fmt::Display;
use std::path::Path;

use serde::{Serialize, Serializer};

use crate::output::{OutputError, write_atomic};

/// CSV text: the `header` record, then one record per row (quoted where a
/// cell needs it, which no cell of these tables does).
pub(crate) fn csv_bytes<R: Serialize>(
    header: &[impl AsRef<[u8]>],
    rows: impl IntoIterator<Item = R>,
) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    writer.write_record(header)?;
    for row in rows {
        writer.serialize(row)?;
    }
    writer
        .into_inner()
        .map_err(|error| csv::Error::from(error.into_error()))
}

/// Writes [`csv_bytes`] of `header` and `rows` to `path`, atomically.
pub(crate) fn write_csv<R: Serialize>(
    path: &Path,
    header: &[impl AsRef<[u8]>],
    rows: impl IntoIterator<Item = R>,
) -> Result<(), OutputError> {
    let bytes = csv_bytes(header, rows).map_err(|error| OutputError::encode(path, error))?;
    write_atomic(path, &bytes)
}

/// Serialises a cell as its `Display` text (`serialize_with`).
pub(crate) fn display<T: Display, S: Serializer>(
    value: &T,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    serializer.collect_str(value)
}

/// Serialises an optional cell as its `Display` text, or empty when `None`.
pub(crate) fn display_or_empty<T: Display, S: Serializer>(
    value: &Option<T>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    match value {
        Some(value) => serializer.collect_str(value),
        None => serializer.serialize_str(""),
    }
}

/// A float cell with `DIGITS` digits after the point (`{:.DIGITS}`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fixed<const DIGITS: usize>(pub f64);

impl<const DIGITS: usize> Serialize for Fixed<DIGITS> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(&format_args!("{:.*}", DIGITS, self.0))
    }
}

/// A float cell in scientific notation with `DIGITS` digits after the
/// point (`{:.DIGITS e}`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sci<const DIGITS: usize>(pub f64);

impl<const DIGITS: usize> Serialize for Sci<DIGITS> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(&format_args!("{:.*e}", DIGITS, self.0))
    }
}

/// A Markdown table with `header` and `rows`.
pub(crate) fn markdown_table(header: &[String], rows: &[Vec<String>]) -> String {
    let mut text = format!(
        "| {} |\n|{}\n",
        header.join(" | "),
        "---|".repeat(header.len())
    );
    for row in rows {
        text.push_str(&format!("| {} |\n", row.join(" | ")));
    }
    text
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The header the `csv` crate derives from a row struct's field names
    /// (to check it against the header a table writes).
    pub(crate) fn serde_header<R: Serialize>(row: R) -> String {
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.serialize(row).expect("the row serialises");
        let text = String::from_utf8(writer.into_inner().expect("flushes")).expect("UTF-8");
        text.lines().next().unwrap_or_default().to_owned()
    }

    #[derive(Serialize)]
    struct Row {
        #[serde(serialize_with = "display")]
        plain: f64,
        fixed: Fixed<6>,
        sci: Sci<9>,
        #[serde(serialize_with = "display_or_empty")]
        none: Option<f64>,
        #[serde(serialize_with = "display_or_empty")]
        some: Option<f64>,
        flag: bool,
        count: usize,
        many: Vec<Fixed<1>>,
    }

    #[test]
    fn cells_print_as_format_does() {
        let row = |x: f64| Row {
            plain: x,
            fixed: Fixed(x),
            sci: Sci(x),
            none: None,
            some: Some(x),
            flag: true,
            count: 7,
            many: vec![Fixed(x), Fixed(-x)],
        };
        let values = [2.0, 0.25, -1e-7, 1e21, 123.456789123, 0.0, -0.0, f64::NAN];
        let bytes = csv_bytes(&["a"; 9], values.map(row)).expect("serialises");
        let mut expected = "a,a,a,a,a,a,a,a,a\n".to_owned();
        for x in values {
            expected += &format!("{x},{x:.6},{x:.9e},,{x},true,7,{x:.1},{:.1}\n", -x);
        }
        assert_eq!(String::from_utf8(bytes).unwrap(), expected);
    }

    #[test]
    fn a_table_with_no_rows_is_its_header() {
        let bytes = csv_bytes(&["x", "y"], Vec::<(u8, u8)>::new()).expect("serialises");
        assert_eq!(bytes, b"x,y\n");
    }
}
