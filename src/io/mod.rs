//! Bytes in and out: bounded reads of text files and standard input
//! ([`text`]), atomic writes, the record splitter of delimited text
//! ([`records`]), the JSON writer ([`json`]), the hashes ([`hash`]: SHA-256, FNV-1a) and the
//! XML escaper ([`xml_escape`]). What
//! the files mean is [`crate::formats`]'s.

pub mod hash;
pub mod json;
pub mod records;
pub mod text;

pub use records::CsvLines;
pub use text::{
    check_out_dir, check_out_path, is_stdio, line_of_offset, read_bytes, read_text, read_text_with, text_of, write_atomic, MAX_FILE_BYTES,
    MAX_LINE_BYTES, MAX_TOML_BYTES,
};

/// Text for XML (SVG, HTML, URDF) content and attribute values: `&`, `<`,
/// `>` and `"` escaped.
pub fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
