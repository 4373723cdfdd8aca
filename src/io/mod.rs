//! Files: robot TOML, measurement CSV, result JSON (INTERFACE.md). Units are
//! converted here; everything inside is mm and radians.

pub mod base_frame;
pub mod import;
pub mod json;
mod measurements;
mod records;
pub mod report;
mod result;
pub mod result_terms;
mod robot;
pub mod sha256;
mod sim;
pub mod svg;
mod text;
mod urdf;
mod urdf_nominal;

pub use measurements::{parse_measurements, read_measurements, write_measurements};
pub use records::CsvLines;
pub use result::{
    parameter_to_file, read_result, result_file, write_json_atomic, AxisOut, BaseFrameOut, DhOut, DhStdOut, IdentifiabilityOut, InputOut,
    MdhOut, MountingOut, ProvenanceOut, ResidualsOut, ResultFile, SolverStageOut,
};
pub use robot::{parse_robot, read_robot, read_robot_hashed, read_targets, robot_to_toml};
pub use sim::{
    injected_terms, merge_partials, parse_partials, parse_study_config_json, partials_json, partials_line, read_study_config, truth_file,
    SimulateArgs, StudyTable,
};
pub use text::{
    check_out_dir, check_out_path, is_stdio, line_of_offset, read_bytes, read_text, read_text_with, text_of, write_atomic, MAX_FILE_BYTES,
    MAX_LINE_BYTES, MAX_TOML_BYTES,
};
pub use urdf::{align_chains, at_zero_reading, read_urdf, to_urdf, update_urdf, Urdf, UrdfChain, UrdfJoint, UrdfSpec, NOMINAL_MATCH_MM};
