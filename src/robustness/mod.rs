//! Robustness beyond the paper (issue 46, SPEC §5): every controller -- the PD and the
//! trained actors of sealed runs -- scored over perturbations of the nominal environment
//! (currents, hydrodynamic coefficients, surge speed, thrust saturation, sensor noise), every
//! controller at a point on the same episodes (common random numbers).

mod evaluate;
mod spec;
mod table;

pub use evaluate::{controllers, run, score, Controller, Outcome};
pub use spec::{Axis, Point, Protocol, RobustnessSpec};
pub use table::{gather, write_rows, RobustnessRow};
