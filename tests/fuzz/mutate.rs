//! Seeded mutations of text inputs for tests/fuzz.rs: byte flips, bad
//! UTF-8, truncations, swapped / duplicated / deleted lines, swapped and
//! duplicated CSV columns, extreme numbers, TOML and JSON type confusion.

/// SplitMix64: a small seeded generator, the same stream on every machine.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// The kind of file being mutated: decides which structural mutations apply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    Csv,
    Toml,
    Json,
    /// JSON whose every field is mutated about equally often: the JSON
    /// mutations plus [`json_field_op`] (the ISO 9283 evaluation, a file
    /// mostly of its points' lines, whose few figures a mutation of a
    /// random line seldom reaches).
    JsonFields,
    /// Whitespace-separated text (a SpatialAnalyzer export): byte, line and number mutations.
    Text,
    /// XML (a URDF): byte, line and number mutations and attribute values.
    Xml,
}

/// Numbers at the edges of f64 and the words that parse as non-finite.
pub const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "1e309",
    "5e-324",
    "-5e-324",
    "1e-320",
    "1e-200",
    "1e100",
    "1e300",
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "Infinity",
    "-0",
    "0",
    "-0.0",
    "1",
    "-1",
    "99999999999999999999999",
    "0x10",
    "1_0",
    "+.5",
    ".",
    "-",
    "",
];

/// Values of the wrong type for TOML keys.
const TOML_VALUES: &[&str] = &[
    "\"x\"",
    "\"\"",
    "true",
    "[]",
    "[1, 2]",
    "[\"R\"]",
    "[[1]]",
    "{ a = 1 }",
    "1979-05-27",
    "1.5",
    "-1",
    "0",
    "1e308",
    "nan",
    "inf",
    "\"R\"",
    "\"P\"",
    "\"Q\"",
    "[\"R\", \"P\"]",
    "[\"R\", \"R\", \"R\", \"R\", \"R\", \"R\", \"R\"]",
    "\"m\"",
    "\"cm\"",
];

/// Values of the wrong type for JSON values.
const JSON_VALUES: &[&str] =
    &["null", "\"x\"", "\"1.0\"", "true", "[]", "{}", "[1]", "0", "-0", "1e308", "-1e308", "5e-324", "1e400", "\"P\"", "\"R\"", "\"cm\""];

const BAD_UTF8: &[&[u8]] = &[b"\xff", b"\xfe\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x80", b"\xe2\x82", b"\xf0\x9f\x98", b"\x00"];

/// One mutation of `data`, described in words for the failure report.
pub fn mutate(rng: &mut Rng, data: &[u8], kind: Kind) -> (Vec<u8>, String) {
    let n_ops = match kind {
        Kind::Csv => 16,
        Kind::Toml => 13,
        Kind::Json => 13,
        Kind::JsonFields => 17,
        Kind::Text => 9,
        Kind::Xml => 11,
    };
    let op = rng.below(n_ops);
    let text = || String::from_utf8_lossy(data).into_owned();
    match op {
        0 => {
            let mut d = data.to_vec();
            let i = rng.below(d.len());
            let bit = 1u8 << rng.below(8);
            d[i] ^= bit;
            (d, format!("flip bit {bit:#x} of byte {i}"))
        }
        1 => {
            let mut d = data.to_vec();
            let i = rng.below(d.len());
            let b = *rng.pick(b"\0\xff\n\r,;\"#=[]{}. -e0x\t\\'");
            d[i] = b;
            (d, format!("byte {i} := {b:#x}"))
        }
        2 => {
            let i = rng.below(data.len());
            (data[..i].to_vec(), format!("truncate at byte {i}"))
        }
        3 => {
            let bad = rng.pick(BAD_UTF8);
            let i = rng.below(data.len());
            let mut d = data[..i].to_vec();
            d.extend_from_slice(bad);
            d.extend_from_slice(&data[i..]);
            (d, format!("insert bad UTF-8 {bad:x?} at byte {i}"))
        }
        4 => line_op(rng, &text()),
        5 => line_op(rng, &text()),
        6..=8 => number_op(rng, &text(), kind),
        _ => match kind {
            Kind::Csv => csv_op(rng, &text(), op),
            Kind::Toml => {
                let t = text();
                if op % 2 == 0 {
                    value_op(rng, &t, '=', TOML_VALUES, "toml")
                } else {
                    toml_structure_op(rng, &t)
                }
            }
            Kind::Json => value_op(rng, &text(), ':', JSON_VALUES, "json"),
            Kind::JsonFields if op < 13 => value_op(rng, &text(), ':', JSON_VALUES, "json"),
            Kind::JsonFields => json_field_op(rng, &text()),
            Kind::Xml => xml_attribute_op(rng, &text()),
            Kind::Text => unreachable!("text has {n_ops} operations"),
        },
    }
}

fn lines_of(t: &str) -> Vec<String> {
    t.lines().map(str::to_owned).collect()
}

fn join(lines: &[String]) -> Vec<u8> {
    let mut s = lines.join("\n");
    s.push('\n');
    s.into_bytes()
}

fn line_op(rng: &mut Rng, t: &str) -> (Vec<u8>, String) {
    let mut l = lines_of(t);
    if l.len() < 2 {
        return (join(&l), "no-op (one line)".into());
    }
    let i = rng.below(l.len());
    let j = rng.below(l.len());
    match rng.below(4) {
        0 => {
            l.swap(i, j);
            (join(&l), format!("swap lines {} and {}", i + 1, j + 1))
        }
        1 => {
            let c = l[i].clone();
            l.insert(j, c);
            (join(&l), format!("duplicate line {} before line {}", i + 1, j + 1))
        }
        2 => {
            l.remove(i);
            (join(&l), format!("delete line {}", i + 1))
        }
        _ => {
            let k = rng.below(l[i].len() + 1);
            let cut: String = l[i].chars().take(k).collect();
            l[i] = cut;
            (join(&l), format!("cut line {} to {k} chars", i + 1))
        }
    }
}

/// Byte spans of the numbers in `t` (a digit, or a sign or dot before one).
fn number_spans(t: &str) -> Vec<(usize, usize)> {
    let b = t.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() || (matches!(b[i], b'-' | b'+' | b'.') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let inside_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !inside_word {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'-' | b'+')) {
                i += 1;
            }
            if i < b.len() && (b[i].is_ascii_alphabetic() || b[i] == b'_') {
                continue; // part of a name such as 1abc
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn number_op(rng: &mut Rng, t: &str, kind: Kind) -> (Vec<u8>, String) {
    let mut spans = number_spans(t);
    if matches!(kind, Kind::Json | Kind::JsonFields) {
        // a digit inside a JSON string (a name such as "axis 3 direction
        // (tilt 1)") is text: "nan" there is a name, not a number
        spans.retain(|&(s, _)| !inside_json_string(t, s));
    }
    if spans.is_empty() {
        return (t.as_bytes().to_vec(), "no-op (no number)".into());
    }
    let mut v = *rng.pick(EXTREMES);
    if matches!(kind, Kind::Json | Kind::JsonFields) && !v.starts_with(|c: char| c.is_ascii_digit() || c == '-') {
        v = *rng.pick(&["1e308", "-1e308", "5e-324", "1e-320", "1e300", "-0", "1e400", "-1e400"]);
    }
    let (s, e) = *rng.pick(&spans);
    if rng.below(4) == 0 && kind == Kind::Csv {
        // every number of one column (the same field index on every row)
        return whole_column(t, s, v);
    }
    let mut out = String::with_capacity(t.len());
    out.push_str(&t[..s]);
    out.push_str(v);
    out.push_str(&t[e..]);
    (out.into_bytes(), format!("number '{}' at byte {s} := '{v}'", &t[s..e]))
}

/// Whether byte `at` of JSON text `t` lies inside a string literal (an odd
/// number of unescaped quotes before it on its line; axcal writes no
/// multi-line strings).
fn inside_json_string(t: &str, at: usize) -> bool {
    let start = t[..at].rfind('\n').map_or(0, |p| p + 1);
    let (mut inside, mut escaped) = (false, false);
    for b in t[start..at].bytes() {
        match b {
            b'\\' if inside => escaped = !escaped,
            b'"' if !escaped => inside = !inside,
            _ => escaped = false,
        }
        if b != b'\\' {
            escaped = false;
        }
    }
    inside
}

/// The field of `t` holding byte `at`, replaced by `v` on every data row.
fn whole_column(t: &str, at: usize, v: &str) -> (Vec<u8>, String) {
    let line_start = t[..at].rfind('\n').map_or(0, |p| p + 1);
    let col = t[line_start..at].matches(',').count();
    let out: Vec<String> = t
        .lines()
        .map(|l| {
            if l.starts_with('#') || l.starts_with("pose") || l.starts_with("id") {
                return l.to_owned();
            }
            let mut f: Vec<&str> = l.split(',').collect();
            if col < f.len() {
                f[col] = v;
            }
            f.join(",")
        })
        .collect();
    (join(&out), format!("column {} := '{v}' on every row", col + 1))
}

fn csv_op(rng: &mut Rng, t: &str, op: usize) -> (Vec<u8>, String) {
    let l = lines_of(t);
    let data: Vec<usize> = (0..l.len()).filter(|&i| !l[i].starts_with('#')).collect();
    if data.is_empty() {
        return (t.as_bytes().to_vec(), "no-op (no rows)".into());
    }
    let width = l[data[0]].split(',').count();
    let (a, b) = (rng.below(width), rng.below(width));
    let map_rows = |f: &dyn Fn(&mut Vec<String>)| -> Vec<u8> {
        let out: Vec<String> = l
            .iter()
            .map(|r| {
                if r.starts_with('#') {
                    return r.clone();
                }
                let mut v: Vec<String> = r.split(',').map(str::to_owned).collect();
                f(&mut v);
                v.join(",")
            })
            .collect();
        join(&out)
    };
    match op {
        9 => (
            map_rows(&|v| {
                if a < v.len() && b < v.len() {
                    v.swap(a, b)
                }
            }),
            format!("swap columns {} and {}", a + 1, b + 1),
        ),
        10 => (
            map_rows(&|v| {
                if a < v.len() {
                    let c = v[a].clone();
                    v.insert(b.min(v.len()), c)
                }
            }),
            format!("duplicate column {} at {}", a + 1, b + 1),
        ),
        11 => (
            map_rows(&|v| {
                if a < v.len() {
                    v.remove(a);
                }
            }),
            format!("delete column {}", a + 1),
        ),
        12 => {
            // swap two fields of one row only
            let mut out = l.clone();
            let r = *rng.pick(&data);
            let mut v: Vec<String> = out[r].split(',').map(str::to_owned).collect();
            if a < v.len() && b < v.len() {
                v.swap(a, b);
            }
            out[r] = v.join(",");
            (join(&out), format!("swap fields {} and {} of line {}", a + 1, b + 1, r + 1))
        }
        13 => {
            // add a column: sigma or an extra reading, with an extreme value
            let name = *rng.pick(&["sigma", "q7", "sweep", "time", "order", "x", "SIGMA", "joint"]);
            let val = *rng.pick(EXTREMES);
            let first = data[0];
            let out: Vec<String> = l
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    if r.starts_with('#') {
                        r.clone()
                    } else if i == first {
                        format!("{r},{name}")
                    } else {
                        format!("{r},{val}")
                    }
                })
                .collect();
            (join(&out), format!("add column '{name}' = '{val}'"))
        }
        14 => {
            // a quoted field with a newline or a very long field
            let mut out = l.clone();
            let r = *rng.pick(&data);
            let mut v: Vec<String> = out[r].split(',').map(str::to_owned).collect();
            let what = if rng.below(2) == 0 { "\"a\nb\"".to_owned() } else { "y".repeat(100_000) };
            if a < v.len() {
                v[a] = what.clone();
            }
            out[r] = v.join(",");
            (join(&out), format!("field {} of line {} := {} chars (quoted newline or long)", a + 1, r + 1, what.len()))
        }
        _ => {
            // the header after a comment, a blank line or CRLF endings
            match rng.below(3) {
                0 => {
                    let mut out = l.clone();
                    out.insert(data[0], String::new());
                    (join(&out), "blank line before the header".into())
                }
                1 => (t.replace('\n', "\r\n").into_bytes(), "CRLF line endings".into()),
                _ => {
                    let mut out = l.clone();
                    let r = *rng.pick(&data);
                    out[r] = out[r].to_uppercase();
                    (join(&out), format!("line {} upper-cased", r + 1))
                }
            }
        }
    }
}

/// A `key SEP value` line's value replaced by one of `values`.
fn value_op(rng: &mut Rng, t: &str, sep: char, values: &[&str], what: &str) -> (Vec<u8>, String) {
    let mut l = lines_of(t);
    let cand: Vec<usize> = (0..l.len()).filter(|&i| l[i].contains(sep) && !l[i].trim_start().starts_with('#')).collect();
    if cand.is_empty() {
        return (t.as_bytes().to_vec(), "no-op (no key)".into());
    }
    let i = *rng.pick(&cand);
    let p = l[i].find(sep).unwrap();
    let v = *rng.pick(values);
    let trail = if what == "json" && l[i].trim_end().ends_with(',') { "," } else { "" };
    let old = l[i].clone();
    l[i] = format!("{}{sep} {v}{trail}", &old[..p]);
    (join(&l), format!("{what} value of line {} ('{}') := {v}", i + 1, old.trim()))
}

/// Values of any type for [`json_field_op`]: counts at and beyond their
/// edges, lengths beyond any, the edges of f64, pose and target names
/// inside and outside the fuzz's run (P1..P5, S1 and S2), units, containers.
const FIELD_VALUES: &[&str] = &[
    "-1",
    "0",
    "1",
    "2",
    "3",
    "6",
    "1000",
    "1e6",
    "1e9",
    "-1e308",
    "1e308",
    "5e-324",
    "0.5",
    "-0.5",
    "18446744073709551616",
    "null",
    "true",
    "\"\"",
    "\"P0\"",
    "\"P1\"",
    "\"P6\"",
    "\"P01\"",
    "\"S1\"",
    "\"S9\"",
    "\"nominal\"",
    "\"calibrated\"",
    "\"m\"",
    "\"in\"",
    "[]",
    "[1, 2]",
    "{}",
];

/// A JSON field chosen by its key's name (every name equally likely,
/// however often it occurs), one of its lines, and its value (or one
/// element of a one-line array) set to one of [`FIELD_VALUES`]. Keys
/// opening an object or an array over lines are left to the other
/// mutations.
fn json_field_op(rng: &mut Rng, t: &str) -> (Vec<u8>, String) {
    let mut l = lines_of(t);
    let mut names: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, line) in l.iter().enumerate() {
        let Some(rest) = line.trim_start().strip_prefix('"') else { continue };
        let Some((key, value)) = rest.split_once("\": ") else { continue };
        let v = value.trim_end().trim_end_matches(',');
        if v.is_empty() || v == "{" || v == "[" {
            continue;
        }
        match names.iter_mut().find(|(k, _)| k == key) {
            Some((_, at)) => at.push(i),
            None => names.push((key.to_string(), vec![i])),
        }
    }
    if names.is_empty() {
        return (t.as_bytes().to_vec(), "no-op (no field)".into());
    }
    let (key, at) = rng.pick(&names).clone();
    let i = *rng.pick(&at);
    let new = *rng.pick(FIELD_VALUES);
    let line = l[i].clone();
    let p = line.find("\": ").unwrap() + 3;
    let trail = if line.trim_end().ends_with(',') { "," } else { "" };
    let v = line[p..].trim_end().trim_end_matches(',');
    let inner = v.strip_prefix('[').and_then(|x| x.strip_suffix(']')).filter(|x| !x.is_empty());
    let value = match inner {
        Some(x) if rng.below(2) == 0 => {
            let mut el: Vec<&str> = x.split(", ").collect();
            let k = rng.below(el.len());
            el[k] = new;
            format!("[{}]", el.join(", "))
        }
        _ => new.to_string(),
    };
    l[i] = format!("{}{value}{trail}", &line[..p]);
    (join(&l), format!("field '{key}' of line {} := {value}", i + 1))
}

/// TOML structure: tables renamed, arrays of tables turned into tables, keys
/// duplicated, a [[nominal]] dropped or added.
fn toml_structure_op(rng: &mut Rng, t: &str) -> (Vec<u8>, String) {
    let l = lines_of(t);
    match rng.below(4) {
        0 => (t.replacen("[[nominal]]", "[nominal]", 1).into_bytes(), "first [[nominal]] as [nominal]".into()),
        1 => {
            // drop the k-th [[nominal]] table (4 lines after it)
            let heads: Vec<usize> = (0..l.len()).filter(|&i| l[i].trim() == "[[nominal]]").collect();
            if heads.is_empty() {
                return (t.as_bytes().to_vec(), "no-op (no nominal)".into());
            }
            let h = *rng.pick(&heads);
            let end = (h + 5).min(l.len());
            let out: Vec<String> = l[..h].iter().chain(&l[end..]).cloned().collect();
            (join(&out), format!("drop the [[nominal]] at line {}", h + 1))
        }
        2 => {
            let extra = *rng.pick(&[
                "[tracker]\nsigma_range = 1e-320\nsigma_angle_urad = 2\n",
                "[tracker]\nsigma_range = 0.01\nsigma_angle_urad = 1e308\n",
                "[[coupling]]\njoint = 3\nwith = 2\nfactor = 1e308\n",
                "[[coupling]]\njoint = 3\nwith = 3\nfactor = 1\n",
                "[[limits]]\njoint = 2\nmin = 170\nmax = -170\n",
                "[[limits]]\njoint = 9\nmin = -1\nmax = 1\n",
                "[[terms]]\njoint = 2\nuse = [\"scale\", \"bogus\"]\n",
                "[[terms]]\njoint = 2\nuse = [\"scale\", \"harmonic1\", \"gravity\"]\n",
                "[[mass]]\nlink = 2\nkg = -1\ncom = [0, 0]\n",
                "[[nominal]]\ntheta = 0\nd = 1e300\na = 0\nalpha = 90\n",
                "[tracker]\nposition = [1e308, 0, 0]\nsigma_range = 0.01\nsigma_angle_urad = 2\n",
            ]);
            let mut s = t.to_owned();
            s.push_str(extra);
            (s.into_bytes(), format!("append {extra:?}"))
        }
        _ => {
            let keys: Vec<usize> = (0..l.len()).filter(|&i| l[i].contains('=')).collect();
            if keys.is_empty() {
                return (t.as_bytes().to_vec(), "no-op (no key)".into());
            }
            let i = *rng.pick(&keys);
            let mut out = l.clone();
            out.insert(i, l[i].clone());
            (join(&out), format!("duplicate key line {}", i + 1))
        }
    }
}

/// Attribute values that are wrong in a URDF: empty, non-finite, not a
/// number, too few or too many numbers, names of nothing.
const XML_VALUES: &[&str] = &[
    "",
    "nan",
    "inf",
    "1e309",
    "-1e309",
    "x",
    "0 0",
    "1 2 3 4",
    "1e308 1e308 1e308",
    "5e-324 0 0",
    "0 0 0",
    "revolute",
    "fixed",
    "nowhere",
];

/// One `name="value"` attribute's value replaced by one of [`XML_VALUES`].
fn xml_attribute_op(rng: &mut Rng, t: &str) -> (Vec<u8>, String) {
    let spans: Vec<(usize, usize)> = t.match_indices("=\"").filter_map(|(i, _)| t[i + 2..].find('"').map(|e| (i + 2, i + 2 + e))).collect();
    if spans.is_empty() {
        return (t.as_bytes().to_vec(), "no-op (no attribute)".into());
    }
    let (s, e) = *rng.pick(&spans);
    let v = *rng.pick(XML_VALUES);
    let mut out = String::with_capacity(t.len());
    out.push_str(&t[..s]);
    out.push_str(v);
    out.push_str(&t[e..]);
    (out.into_bytes(), format!("attribute value '{}' at byte {s} := '{v}'", &t[s..e]))
}
