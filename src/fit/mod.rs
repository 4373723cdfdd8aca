//! Geometric fits that know nothing of chains: the seed paper's two-pose
//! closed form, the circle through three points, and the residuals of a
//! point moved by one joint used by the circle and chain fits.

pub mod residuals;
pub mod two_pose;
