//! One fully connected layer `y = act(W x + b)` whose input may come in several blocks
//! (the critic's joint layer reads the state and the action branches without a concat copy:
//! the column blocks of a column-major W are contiguous).

use nalgebra::{Dyn, MatrixView, MatrixViewMut};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use super::{Products, Real, Strided, WeightPacks, Weights};

/// A strided read-only matrix view.
pub(crate) type View<'a, T> = MatrixView<'a, T, Dyn, Dyn, Dyn, Dyn>;
/// A strided mutable matrix view.
pub(crate) type ViewMut<'a, T> = MatrixViewMut<'a, T, Dyn, Dyn, Dyn, Dyn>;

/// The column-major `rows x cols` matrix stored contiguously in `data`.
pub(crate) fn view<T: Real>(data: &[T], rows: usize, cols: usize) -> View<'_, T> {
    View::from_slice_with_strides_generic(
        &data[..rows * cols],
        Dyn(rows),
        Dyn(cols),
        Dyn(1),
        Dyn(rows),
    )
}

/// The transpose (`cols x rows`) of the column-major `rows x cols` matrix in `data`, without a copy.
pub(crate) fn view_t<T: Real>(data: &[T], rows: usize, cols: usize) -> View<'_, T> {
    View::from_slice_with_strides_generic(
        &data[..rows * cols],
        Dyn(cols),
        Dyn(rows),
        Dyn(rows),
        Dyn(1),
    )
}

/// The column-major `rows x cols` matrix stored contiguously in `data`, mutable.
pub(crate) fn view_mut<T: Real>(data: &mut [T], rows: usize, cols: usize) -> ViewMut<'_, T> {
    ViewMut::from_slice_with_strides_generic(
        &mut data[..rows * cols],
        Dyn(rows),
        Dyn(cols),
        Dyn(1),
        Dyn(rows),
    )
}

/// `c = alpha a b + beta c` on nalgebra views, through matrixmultiply's kernels (or the bf16
/// ones, or the f32 panel path, as `products`, `packs` and the CPU decide: see
/// [`Real::gemm_raw`]).
///
/// (nalgebra's own `gemm` forwards large products to the same kernels but falls back to
/// column-wise loops below 6 rows or columns; those loops corrupted memory on strided views
/// here, and the kernels are as fast at every shape we use.)
pub(crate) fn gemm<T: Real>(
    (products, packs): (&mut Products, Option<(&WeightPacks, &[f32])>),
    alpha: T,
    a: &View<'_, T>,
    b: &View<'_, T>,
    beta: T,
    c: &mut ViewMut<'_, T>,
) {
    let (a, b) = (
        Strided::new(a.as_ptr(), a.shape(), a.strides()),
        Strided::new(b.as_ptr(), b.shape(), b.strides()),
    );
    let c = Strided::new(c.as_mut_ptr(), c.shape(), c.strides());
    // SAFETY: the views carry their shapes and strides and were bounds-checked on creation
    // (gemm_raw checks that the shapes agree); `c` is a mutable view, so it cannot alias `a`
    // or `b`.
    unsafe { T::gemm_raw(products, packs, alpha, a, b, beta, c) }
}

/// Output non-linearity of a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    /// max(0, z).
    Relu,
    /// tanh(z).
    Tanh,
    /// z.
    Linear,
}

impl Activation {
    fn apply<T: Real>(self, y: &mut [T]) {
        match self {
            Activation::Relu => y.iter_mut().for_each(|v| *v = v.max(T::zero())),
            Activation::Tanh => y.iter_mut().for_each(|v| *v = v.tanh()),
            Activation::Linear => {}
        }
    }

    /// Turns dL/dy into dL/dz in place, from the activated output y.
    fn backprop<T: Real>(self, y: &[T], dy: &mut [T]) {
        match self {
            Activation::Relu => T::relu_backprop(y, dy),
            Activation::Tanh => dy
                .iter_mut()
                .zip(y)
                .for_each(|(d, &v)| *d *= T::one() - v * v),
            Activation::Linear => {}
        }
    }
}

/// A dense layer: its shape, activation and where its parameters sit in the network's vector
/// (weights column-major `outputs x inputs`, then the bias).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// Widths of the input blocks (their sum is the fan-in).
    pub input_blocks: Vec<usize>,
    /// Number of outputs.
    pub outputs: usize,
    /// Output non-linearity.
    pub activation: Activation,
    /// Offset of the weights in the parameter vector.
    pub offset: usize,
}

impl Dense {
    /// Fan-in.
    pub fn inputs(&self) -> usize {
        self.input_blocks.iter().sum()
    }

    /// Number of parameters (weights and bias).
    pub fn num_params(&self) -> usize {
        self.outputs * (self.inputs() + 1)
    }

    fn bias_offset(&self) -> usize {
        self.offset + self.outputs * self.inputs()
    }

    /// Offset (within the weights) and width of input block `k`.
    fn block(&self, k: usize) -> (usize, usize) {
        let start: usize = self.input_blocks[..k].iter().sum();
        (self.offset + self.outputs * start, self.input_blocks[k])
    }

    /// Fills the layer's parameters: U(-limit, limit), limit = 1/sqrt(fan_in) unless given.
    pub fn init<T: Real>(&self, params: &mut [T], limit: Option<f64>, rng: &mut dyn Rng) {
        let limit = limit.unwrap_or(1.0 / (self.inputs() as f64).sqrt());
        for p in &mut params[self.offset..self.offset + self.num_params()] {
            *p = T::of_f64(rng.random_range(-limit..limit));
        }
    }

    /// `y = act(W x + b)` for a batch; `inputs[k]` is block k (`input_blocks[k] x batch`);
    /// the products as `products` computes them.
    pub fn forward<T: Real>(
        &self,
        weights: Weights<'_, T>,
        inputs: &[&[T]],
        y: &mut [T],
        batch: usize,
        products: &mut Products,
    ) {
        let (params, packs) = (weights.params, weights.packed());
        let out = self.outputs;
        let bias = &params[self.bias_offset()..self.bias_offset() + out];
        let y = &mut y[..out * batch];
        for column in y.chunks_exact_mut(out) {
            column.copy_from_slice(bias);
        }
        let mut ym = view_mut(y, out, batch);
        for (k, x) in inputs.iter().enumerate() {
            let (w, width) = self.block(k);
            let wm = view(&params[w..], out, width);
            let x = view(x, width, batch);
            gemm(
                (&mut *products, packs),
                T::one(),
                &wm,
                &x,
                T::one(),
                &mut ym,
            );
        }
        self.activation.apply(y);
    }

    /// Backward pass. `dy` holds dL/dy on entry and dL/dz on exit. Writes the parameter
    /// gradients into `grads` (same layout as the parameters) when given, and dL/dx of block k
    /// into `input_grads[k]` when that is `Some`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward<T: Real>(
        &self,
        weights: Weights<'_, T>,
        inputs: &[&[T]],
        y: &[T],
        dy: &mut [T],
        grads: Option<&mut [T]>,
        input_grads: &mut [Option<&mut [T]>],
        batch: usize,
        products: &mut Products,
    ) {
        let (params, packs) = (weights.params, weights.packed());
        let out = self.outputs;
        let dy = &mut dy[..out * batch];
        self.activation.backprop(&y[..out * batch], dy);
        let dz = view(dy, out, batch);
        if let Some(g) = grads {
            for (k, x) in inputs.iter().enumerate() {
                let (w, width) = self.block(k);
                let mut gw = view_mut(&mut g[w..], out, width);
                let xt = view_t(x, width, batch);
                gemm(
                    (&mut *products, packs),
                    T::one(),
                    &dz,
                    &xt,
                    T::zero(),
                    &mut gw,
                );
            }
            let b = self.bias_offset();
            let gb = &mut g[b..b + out];
            gb.copy_from_slice(&dy[..out]);
            for column in dy.chunks_exact(out).skip(1) {
                gb.iter_mut().zip(column).for_each(|(s, &v)| *s += v);
            }
        }
        for (k, dx) in input_grads.iter_mut().enumerate() {
            if let Some(dx) = dx {
                let (w, width) = self.block(k);
                let mut dxm = view_mut(dx, width, batch);
                gemm(
                    (&mut *products, packs),
                    T::one(),
                    &view_t(&params[w..], out, width),
                    &dz,
                    T::zero(),
                    &mut dxm,
                );
            }
        }
    }

    /// Multiply-accumulate count of one forward pass per sample.
    pub fn macs(&self) -> usize {
        self.outputs * self.inputs()
    }
}
