//! Geometric fits that know nothing of chains: the seed paper's two-pose
//! closed form, the circle through three points, planes, circles and
//! coaxial circles.

pub mod two_pose;
