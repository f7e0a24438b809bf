//! The paper's own numbers (Shi et al. 2022, Tables 2-4), shown beside ours.

use super::cells::CellKey;
use crate::replay::Algorithm;

/// Table 2's figures for the cell `key` at `p`: the paper's own learner's cells only (a TD3
/// cell has none, whatever its sampler), or TD3's only where `td3_as_paper`
/// ([`crate::report::settings::ReportConfig::td3_as_paper`]).
pub fn table2_of(key: &CellKey, p: f64, td3_as_paper: bool) -> Option<(f64, f64, f64)> {
    table2(key.algorithm(), p).filter(|_| key.learns_with_td3() == td3_as_paper)
}

/// Table 2: (average reward, reward variance, episodes to -40) per algorithm and p (None
/// where the paper has no such cell).
pub fn table2(algorithm: Algorithm, p: f64) -> Option<(f64, f64, f64)> {
    let row = |d: (f64, f64, f64), per: (f64, f64, f64), a: (f64, f64, f64)| match algorithm {
        Algorithm::Ddpg => Some(d),
        Algorithm::PerDdpg => Some(per),
        Algorithm::Aerdpg => Some(a),
        Algorithm::Lap => None,
    };
    if p == 0.0 {
        row(
            (-18.4416, 41.3573, 732.0),
            (-18.7932, 65.8884, 627.0),
            (-16.2437, 30.8670, 647.0),
        )
    } else if p == 0.25 {
        row(
            (-36.6492, 63.3247, 1021.0),
            (-32.6332, 72.3156, 838.0),
            (-34.7070, 53.2815, 894.0),
        )
    } else if p == 0.5 {
        row(
            (-36.3298, 42.4152, 1032.0),
            (-34.1015, 89.9896, 676.0),
            (-30.8198, 70.1450, 663.0),
        )
    } else {
        None
    }
}

/// Table 3 (static target): settling time y, steady-state error y, overshoot y, then z
/// (None for an algorithm the paper does not run).
pub fn table3(algorithm: Algorithm) -> Option<[f64; 6]> {
    match algorithm {
        Algorithm::Ddpg => Some([2.9840, 0.0017, 0.0080, 2.6433, 0.0015, 0.0105]),
        Algorithm::PerDdpg => Some([2.9445, 0.0045, 0.0171, 2.7214, 0.0019, 0.0140]),
        Algorithm::Aerdpg => Some([2.7473, 0.0026, 0.0082, 2.6189, 0.0016, 0.0094]),
        Algorithm::Lap => None,
    }
}

/// Table 4 (dynamic target, p = 0.25): mean |y|, msd y, mean |z|, msd z (None for an
/// algorithm the paper does not run).
pub fn table4(algorithm: Algorithm) -> Option<[f64; 4]> {
    match algorithm {
        Algorithm::Ddpg => Some([0.0415, 0.0013, 0.1282, 0.0015]),
        Algorithm::PerDdpg => Some([0.0792, 0.0027, 0.1415, 0.0026]),
        Algorithm::Aerdpg => Some([0.0399, 0.0012, 0.1349, 0.0020]),
        Algorithm::Lap => None,
    }
}

/// One of the paper's numbers beside ours (`reproduction.{md,csv,tex}`): where it stands in
/// the paper, and our mean over the seeds of the cell that stands for it.
#[derive(Debug, Clone, PartialEq)]
pub struct Beside {
    /// The paper's table: 2, 3 or 4.
    pub table: u8,
    /// The paper's algorithm.
    pub algorithm: Algorithm,
    /// The target-motion probability of the paper's cell (Table 3: 0; Table 4: 0.25).
    pub p: f64,
    /// Our cell's label.
    pub cell: String,
    /// What is measured: the table's column.
    pub quantity: String,
    /// Decimals of the quantity in the tables.
    pub digits: usize,
    /// The paper's number.
    pub paper: f64,
    /// Ours, in the report's units (`report.units`).
    pub ours: Measured,
    /// Ours under the SPEC reward, for Table 2's numbers of runs of another reading read in
    /// their own.
    pub spec: Option<Measured>,
}

/// Our mean over a cell's seeds, with its interval and how many seeds it is over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// The mean and its interval (None: no seed has a value).
    pub interval: Option<Interval>,
    /// How many of the cell's seeds have a value, and of how many.
    pub seeds: (usize, usize),
}

impl Measured {
    /// Whether our interval holds `paper`; None without an interval over 2 seeds or more (one
    /// seed's is a point, and says nothing of the spread).
    pub fn holds(&self, paper: f64) -> Option<bool> {
        self.interval
            .filter(|_| self.seeds.0 >= 2)
            .map(|i| i.lo <= paper && paper <= i.hi)
    }
}

/// A mean with the bounds of its interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The mean.
    pub mean: f64,
    /// The interval's lower bound.
    pub lo: f64,
    /// Its upper bound.
    pub hi: f64,
}
