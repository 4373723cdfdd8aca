//! The kinematic chain in axis-invariant (product-of-exponentials) form and
//! its conversions to DH, Hayati and modified DH (docs/theory.md §4-5).

mod chain;
mod dh;
pub use chain::{Chain, Joint, JointKind};
#[cfg(test)]
pub(crate) use dh::perturbed_rows;
pub use dh::{chain_from_dh, dh_from_chain, dh_in_base, dh_in_own_base, dh_transform, mdh_from_dh, mdh_transform, DhRow, DhTable, MdhRow};
