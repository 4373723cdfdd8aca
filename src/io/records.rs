//! The records of a comma-separated text in memory, as the `csv` crate
//! splits them with axcal's settings (`,` between fields, `"` quoting with
//! `""` for a quote, `#` starting a comment line, any of CR, LF or CR LF
//! ending a record, blank lines skipped, records of any length), each with
//! the line it starts on.
//!
//! Own code for the measurement file, the one large input: no copy of a
//! field that has no quotes (the fields borrow the text), no decoder state
//! machine per byte (fields end at the next `,`, CR or LF, found by a
//! byte search), and the line of each record counted exactly (the `csv`
//! crate's record position is where the previous record ended: the line
//! of a comment or blank line before a row, or of the LF of a CR LF). The
//! fields are checked against the `csv` crate's on random texts (tests).
//!
//! [`CsvLines`] gives the same exact line to the readers that keep the `csv`
//! crate (the delimited importer and joint log, which take other delimiters,
//! and compensate's targets): from the crate's record position it skips what
//! [`Records`] skips between records, checked against [`Records`]' lines on
//! random texts.

use std::borrow::Cow;

/// Splits `text` into records (see the module's documentation).
pub struct Records<'a> {
    text: &'a str,
    pos: usize,
    /// 1-based line at `pos`.
    line: usize,
}

impl<'a> Records<'a> {
    pub fn new(text: &'a str) -> Records<'a> {
        Records { text, pos: 0, line: 1 }
    }

    /// The next record's fields into `fields` (cleared first) and its first
    /// line; None at the end of the text.
    pub fn next_into(&mut self, fields: &mut Vec<Cow<'a, str>>) -> Option<usize> {
        let b = self.text.as_bytes();
        let n = b.len();
        (self.pos, self.line) = skip_between(b, self.pos, self.line);
        if self.pos >= n {
            return None;
        }
        let first_line = self.line;
        fields.clear();
        loop {
            // One field from `pos`: a quoted part (if it starts with a quote),
            // then unquoted bytes up to a comma or a line end.
            let mut field: Cow<'a, str> = Cow::Borrowed("");
            let mut from = self.pos;
            if b.get(self.pos) == Some(&b'"') {
                from += 1;
                loop {
                    let q = find(b, from, |c| c == b'"' || c == b'\n');
                    match q {
                        Some(i) if b[i] == b'\n' => {
                            self.line += 1;
                            append(&mut field, &self.text[from..=i]);
                            from = i + 1;
                        }
                        Some(i) if b.get(i + 1) == Some(&b'"') => {
                            // `""` in a quoted field: one quote.
                            append(&mut field, &self.text[from..=i]);
                            from = i + 2;
                        }
                        Some(i) => {
                            // The closing quote.
                            append(&mut field, &self.text[from..i]);
                            from = i + 1;
                            break;
                        }
                        None => {
                            // No closing quote: the field runs to the end.
                            append(&mut field, &self.text[from..]);
                            from = n;
                            break;
                        }
                    }
                }
            }
            let end = find(b, from, |c| c == b',' || c == b'\n' || c == b'\r').unwrap_or(n);
            append(&mut field, &self.text[from..end]);
            fields.push(field);
            self.pos = end;
            match b.get(end) {
                Some(b',') => self.pos += 1,
                Some(b'\r') if b.get(end + 1) == Some(&b'\n') => {
                    self.pos += 2;
                    self.line += 1;
                    return Some(first_line);
                }
                Some(b'\r') => {
                    self.pos += 1;
                    return Some(first_line);
                }
                Some(_) => {
                    self.pos += 1;
                    self.line += 1;
                    return Some(first_line);
                }
                None => return Some(first_line),
            }
        }
    }
}

/// The exact first line of each record the `csv` crate reads from `text`
/// (with axcal's settings: `#` comments, CR/LF/CR LF ends; any delimiter).
/// The crate's record position is where the previous record ended, i.e.
/// before the comment and blank lines ahead of the record, and at the LF
/// of a CR LF: from that byte this skips what [`Records`] skips between
/// records. Lines are counted incrementally, so the positions must come
/// in file order (as the records are read).
pub struct CsvLines<'a> {
    text: &'a [u8],
    /// Byte up to which LFs have been counted, and the 1-based line there.
    at: usize,
    line: usize,
}

impl<'a> CsvLines<'a> {
    pub fn new(text: &'a str) -> CsvLines<'a> {
        CsvLines { text: text.as_bytes(), at: 0, line: 1 }
    }

    /// The first line of the record (or error) at the `csv` crate's
    /// position `pos`.
    pub fn line(&mut self, pos: &csv::Position) -> usize {
        let b = self.text;
        let byte = (pos.byte() as usize).min(b.len());
        if byte < self.at {
            // Out of order: count from the start.
            (self.at, self.line) = (0, 1);
        }
        self.line += b[self.at..byte].iter().filter(|&&c| c == b'\n').count();
        self.at = byte;
        skip_between(b, byte, self.line).1
    }
}

/// What lies between records from byte `i` on line `line`: line ends and
/// comment lines (to the next LF). Returns the first byte of the next
/// record (`b.len()` at the end) and its line.
#[inline]
fn skip_between(b: &[u8], mut i: usize, mut line: usize) -> (usize, usize) {
    loop {
        match b.get(i) {
            Some(b'\n') => {
                line += 1;
                i += 1;
            }
            Some(b'\r') => i += 1,
            Some(b'#') => match find(b, i, |c| c == b'\n') {
                Some(j) => {
                    line += 1;
                    i = j + 1;
                }
                None => return (b.len(), line),
            },
            _ => return (i.min(b.len()), line),
        }
    }
}

/// First index at or after `from` whose byte matches.
#[inline]
fn find(b: &[u8], from: usize, hit: impl Fn(u8) -> bool) -> Option<usize> {
    b.get(from..)?.iter().position(|&c| hit(c)).map(|i| from + i)
}

/// Appends `s` to a field, copying only when the field already has text.
fn append<'a>(field: &mut Cow<'a, str>, s: &'a str) {
    if field.is_empty() {
        *field = Cow::Borrowed(s);
    } else if !s.is_empty() {
        field.to_mut().push_str(s);
    }
}

#[cfg(test)]
mod tests {
    use super::{CsvLines, Records};

    fn split(text: &str) -> Vec<(usize, Vec<String>)> {
        let mut r = Records::new(text);
        let mut f = Vec::new();
        let mut out = vec![];
        while let Some(line) = r.next_into(&mut f) {
            out.push((line, f.iter().map(|x| x.to_string()).collect()));
        }
        out
    }

    fn by_csv(text: &str) -> Vec<Vec<String>> {
        let mut rdr = csv::ReaderBuilder::new().has_headers(false).comment(Some(b'#')).flexible(true).from_reader(text.as_bytes());
        let mut rec = csv::StringRecord::new();
        let mut out = vec![];
        while rdr.read_record(&mut rec).unwrap() {
            out.push(rec.iter().map(str::to_string).collect());
        }
        out
    }

    /// `n` random texts of up to 40 pieces of `alphabet` (xorshift64 from `seed`).
    fn random_texts<'a>(seed: u64, alphabet: &'a [&'a str], n: usize) -> impl Iterator<Item = String> + 'a {
        let mut x = seed;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        (0..n).map(move |_| {
            let len = next() % 41;
            (0..len).map(|_| alphabet[(next() >> 40) as usize % alphabet.len()]).collect()
        })
    }

    /// The `csv` crate's records, field for field, on random texts over the
    /// bytes that matter (separators, quotes, comment signs, every line end,
    /// spaces, letters, a two-byte character): 20,000 texts up to 40 bytes;
    /// records of blank fields only (which the reader skips) left out.
    #[test]
    fn fields_are_the_csv_crates() {
        let alphabet = ["a", "1", ",", ",", "\"", "\"", "#", "\n", "\r", "\r\n", " ", "é"];
        for t in random_texts(0x2545_F491_4F6C_DD1D, &alphabet, 20_000) {
            // Records of blank fields only are skipped by the reader (csv
            // also makes one of a comment at the very end): compared without.
            let used = |f: &Vec<String>| f.iter().any(|x| !x.trim().is_empty());
            let ours: Vec<Vec<String>> = split(&t).into_iter().map(|(_, f)| f).filter(used).collect();
            let theirs: Vec<Vec<String>> = by_csv(&t).into_iter().filter(used).collect();
            assert_eq!(ours, theirs, "{t:?}");
        }
    }

    /// Each record's line: its first line, whatever comes before it (blank
    /// lines, comments, CR LF or CR ends, a quoted line break).
    #[test]
    fn lines_are_where_records_start() {
        let lines = |t: &str| split(t).into_iter().map(|(l, _)| l).collect::<Vec<_>>();
        assert_eq!(lines("h\na\nb"), [1, 2, 3]);
        assert_eq!(lines("# c\n\nh\n# c\n\na\n"), [3, 6]);
        assert_eq!(lines("h\r\na\r\n\r\nb\r\n"), [1, 2, 4]);
        assert_eq!(lines("h\ra\rb"), [1, 1, 1]);
        assert_eq!(lines("h,\"x\ny\"\na\n"), [1, 3]);
        assert_eq!(split("a,\"b\"\"c\"d,\"\"\n")[0].1, ["a", "b\"cd", ""]);
    }

    /// [`CsvLines`] on the `csv` crate's positions gives [`Records`]' line
    /// for every record, whatever the delimiter: random texts as above.
    #[test]
    fn csv_positions_corrected_to_records_lines() {
        let alphabet = ["a", "1", ",", ";", "\"", "#", "\n", "\n", "\r", "\r\n", "\r\n", " ", "é"];
        for (k, t) in random_texts(0x9E37_79B9_7F4A_7C15, &alphabet, 20_000).enumerate() {
            let used = |f: &Vec<String>| f.iter().any(|x| !x.trim().is_empty());
            // For ';': Records (which splits at ',') on the text with ',' and
            // ';' exchanged has the same records.
            let delim = if k % 2 == 0 { b',' } else { b';' };
            let swap = |c| match c {
                ';' if delim == b';' => ',',
                ',' if delim == b';' => ';',
                c => c,
            };
            let swapped: String = t.chars().map(swap).collect();
            let ours: Vec<usize> = split(&swapped).into_iter().filter(|(_, f)| used(f)).map(|(l, _)| l).collect();
            let mut rdr =
                csv::ReaderBuilder::new().has_headers(false).delimiter(delim).comment(Some(b'#')).flexible(true).from_reader(t.as_bytes());
            let mut rec = csv::StringRecord::new();
            let mut lines = CsvLines::new(&t);
            let mut theirs = vec![];
            while rdr.read_record(&mut rec).unwrap() {
                let line = lines.line(rec.position().unwrap());
                if rec.iter().any(|x| !x.trim().is_empty()) {
                    theirs.push(line);
                }
            }
            assert_eq!(ours, theirs, "{t:?} delimiter {}", delim as char);
        }
    }
}
