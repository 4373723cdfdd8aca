//! Measurement file (CSV, INTERFACE.md "Measurement file"): the reader
//! ([`parse_measurements`]: the header's [`columns`], each row read alone,
//! then placed by the [`builder`]) and the one writer ([`write`]).

mod builder;
mod columns;
mod write;

pub use write::{write_measurements, write_measurements_exact, write_measurements_styled, Style};

use crate::calib::{Dataset, Robot};
use crate::error::{Error, Result};
use crate::io::records::Records;
use crate::io::text::read_text;
use builder::Builder;
use columns::{Columns, Row};
use std::borrow::Cow;
use std::path::Path;

/// Parses and checks a measurement file against a robot (INTERFACE.md's list
/// of bad inputs: each is refused naming the file, the line and the column).
///
/// ```
/// let dir = std::env::temp_dir().join("axcal-doc-meas");
/// std::fs::create_dir_all(&dir).unwrap();
/// let rp = dir.join("r.toml");
/// std::fs::write(&rp, "joints = [\"R\"]\n").unwrap();
/// let mp = dir.join("m.csv");
/// std::fs::write(&mp, "pose,joint,target,x,y,z\np0,1,A,1,0,0\np1,1,A,0,1,0\np2,1,A,-1,0,0\n").unwrap();
/// let robot = axcal::formats::read_robot(&rp).unwrap();
/// let ds = axcal::formats::read_measurements(&mp, &robot).unwrap();
/// assert_eq!(ds.sweeps[0].poses.len(), 3);
/// ```
pub fn read_measurements(path: &Path, robot: &Robot) -> Result<Dataset> {
    parse_measurements(&read_text(path)?, path, robot)
}

/// [`read_measurements`] on text already in memory; `path` names it in
/// errors (the Python module checks arrays this way: one validation).
///
/// The header gives the [`Columns`]; each row is read and checked alone
/// ([`Row::read`]) and then placed in the dataset ([`Builder::add`], which
/// checks it against the rows before it). A new column is a field of
/// `Columns` and of `Row`.
pub fn parse_measurements(text: &str, path: &Path, robot: &Robot) -> Result<Dataset> {
    // Fields borrow the text (trimmed where they are read); one vector of
    // fields reused for every row.
    let mut rdr = Records::new(text);
    let (header, hline) = header_row(&mut rdr, path)?;
    let cols = Columns::of(&header, hline, robot.joints.len(), path)?;
    // Default sweep labels: the joint number.
    let joint_labels: Vec<String> = (0..=robot.joints.len()).map(|j| j.to_string()).collect();
    let mut data = Builder::default();
    let mut rec = Vec::new();
    while let Some(line) = rdr.next_into(&mut rec) {
        if rec.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        let row = Row::read(&rec, line, &cols, robot, &joint_labels, path)?;
        data.add(row, line, robot, path)?;
    }
    let approach = (!cols.dir.is_empty()).then_some(data.approach);
    data.poses.shrink_to_fit(); // the growth's slack, up to half (identify's peak memory, issue #25)
    let ds = Dataset {
        source: path.to_path_buf(),
        header_line: hline,
        targets: data.targets,
        poses: data.poses,
        sweeps: data.sweeps,
        has_readings: !cols.q.is_empty(),
        approach,
        commanded: (!cols.cmd.is_empty()).then_some(data.commanded),
        sweeps_from: None,
    };
    ds.validate(robot)?;
    Ok(ds)
}

/// The first row not blank, and its line.
fn header_row<'a>(rdr: &mut Records<'a>, path: &Path) -> Result<(Vec<Cow<'a, str>>, usize)> {
    let mut header = Vec::new();
    loop {
        match rdr.next_into(&mut header) {
            None => {
                return Err(Error::input(
                    path,
                    Some(1),
                    "empty file: expected a header row (pose,joint,target,x,y,z[,q1..qN][,sigma][,sweep])",
                ))
            }
            Some(_) if header.iter().all(|f| f.trim().is_empty()) => continue,
            Some(line) => return Ok((header, line)),
        }
    }
}
