//! The project's file formats (../shared/spec/INTERFACE.md, docs/formats.md):
//! what each file holds and how it maps to the engine's types. Units are
//! converted here; everything inside is mm and radians.
//!
//! Owns: the robot TOML ([`robot`]), the native measurement CSV
//! ([`measurements`]) and the other point layouts ([`import`]), the result
//! JSON ([`result`], with its terms section [`result_terms`] and base frame
//! [`base_frame`]), URDF export and nominal models ([`urdf`],
//! [`urdf_nominal`]), the simulation and study files ([`sim`], [`study`]) and a
//! plan's files with `axcal plan`'s one library call ([`plan`]). Reading
//! bytes, atomic writes and the JSON writer are [`crate::io`]'s.

pub mod base_frame;
pub mod export;
pub mod import;
pub mod iso;
pub mod iso_file;
pub mod joint_values;
pub mod measurements;
pub mod plan;
pub mod report_meta;
pub mod result;
pub mod result_curves;
pub mod result_drift;
pub mod result_latent;
pub mod result_terms;
pub mod result_variance;
pub mod robot;
pub mod sim;
pub mod study;
pub mod tool;
pub mod urdf;
pub mod urdf_nominal;
pub mod verify;

pub use measurements::{parse_measurements, read_measurements, write_measurements, write_measurements_exact};
pub use result::{
    parameter_to_file, read_result, result_file, write_json_atomic, AxisOut, BaseFrameOut, DhOut, DhStdOut, IdentifiabilityOut, InputOut,
    MdhOut, MountingOut, ProvenanceOut, ResidualsOut, ResultFile, SolverStageOut,
};
pub use robot::{parse_robot, read_robot, read_robot_hashed, read_targets, robot_to_toml};
pub use sim::{injected_curves, injected_terms, load_plan, truth_file, SimulateArgs};
pub use study::{
    merge_partials, parse_partials, parse_shard_spec, parse_study_config_json, partials_json, partials_line, plan_round, plan_shards,
    read_study_config, run_spec, shard_spec_json, shard_study, ShardSpec, StudyTable, SHARD_SPEC_FORMAT,
};
pub use urdf::{align_chains, at_zero_reading, read_urdf, to_urdf, update_urdf, Urdf, UrdfChain, UrdfJoint, UrdfSpec, NOMINAL_MATCH_MM};
