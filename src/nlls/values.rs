//! Parameter blocks' ids, descriptions and values (the leaf every other
//! nlls module builds on).

use super::Manifold;

/// Typed id of a parameter block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParamId(pub usize);

/// Typed id of a residual block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ResidualId(pub usize);

/// One parameter block's description.
pub(crate) struct ParamBlock {
    pub manifold: Manifold,
    pub constant: bool,
    pub eliminate: bool,
    /// Tangent coordinates held at their value (Ceres' `SubsetManifold`),
    /// ascending; empty: none.
    pub held: Vec<usize>,
}

/// Every parameter block's values, flat: block i at `off[i]..off[i + 1]`
/// (one allocation for a problem, however many blocks).
#[derive(Clone, Debug, Default)]
pub(crate) struct Values {
    data: Vec<f64>,
    off: Vec<usize>,
}

impl Values {
    pub fn push(&mut self, v: &[f64]) {
        if self.off.is_empty() {
            self.off.push(0);
        }
        self.data.extend_from_slice(v);
        self.off.push(self.data.len());
    }

    pub fn reserve(&mut self, blocks: usize, values: usize) {
        self.data.reserve(values);
        self.off.reserve(blocks + 1);
    }

    /// Number of blocks.
    pub fn len(&self) -> usize {
        self.off.len().saturating_sub(1)
    }

    /// Every block's values, in order.
    pub fn iter(&self) -> impl Iterator<Item = &[f64]> + '_ {
        (0..self.len()).map(move |i| &self[i])
    }

    /// All values, block after block.
    pub fn flat(&self) -> &[f64] {
        &self.data
    }
}

impl std::ops::Index<usize> for Values {
    type Output = [f64];
    fn index(&self, i: usize) -> &[f64] {
        &self.data[self.off[i]..self.off[i + 1]]
    }
}

impl std::ops::IndexMut<usize> for Values {
    fn index_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[self.off[i]..self.off[i + 1]]
    }
}
