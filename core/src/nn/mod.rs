//! Dense networks with batched forward and backward passes on preallocated buffers.
//!
//! Layout: a batch is a column-major `features x batch` matrix (one sample per column), a
//! weight matrix is column-major `outputs x inputs`, and every parameter of a network lives in
//! one contiguous vector, so that Adam and the soft target update each run as one pass.

mod adam;
mod aligned;
#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod bf16gemm;
mod dense;
pub mod f32gemm;
#[cfg(test)]
mod gemm_testing;
pub mod layout_clock;
mod mlp;
mod operand;
mod precision;
mod real;
mod small_gemm;
mod transpose;
mod weight_packs;

pub use adam::{soft_update, soft_update_segments, Adam, AdamConfig};
pub use aligned::AlignedVec;
pub use dense::{Activation, Dense};
pub use mlp::{Mlp, MlpBuffers};
pub use operand::{Operand, OperandMut, Strided};
pub use precision::{Precision, Products};
pub use real::Real;
pub use weight_packs::{PackKind, WeightPacks, Weights};
