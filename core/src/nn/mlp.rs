//! A stack of dense layers with its per-batch-size buffers.

use super::{Activation, AlignedVec, Dense, Precision, Products, Real, Weights};

/// A multilayer perceptron; its first layer may read several input blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// The layers, input first.
    pub layers: Vec<Dense>,
}

/// Activations and their gradients for one batch size, allocated once, and how the passes
/// on them compute their products (the network's precision).
#[derive(Debug, Clone)]
pub struct MlpBuffers<T> {
    batch: usize,
    acts: Vec<AlignedVec<T>>,
    grads: Vec<AlignedVec<T>>,
    products: Products,
}

impl Mlp {
    /// Layers `hidden` (activation `hidden_activation`) then, if given, an output layer,
    /// with parameters laid out from `offset` on.
    pub fn new(
        input_blocks: Vec<usize>,
        hidden: &[usize],
        hidden_activation: Activation,
        output: Option<(usize, Activation)>,
        offset: usize,
    ) -> Self {
        let mut layers = Vec::new();
        let mut blocks = input_blocks;
        let mut offset = offset;
        let widths = hidden.iter().map(|&w| (w, hidden_activation)).chain(output);
        for (outputs, activation) in widths {
            let layer = Dense {
                input_blocks: blocks,
                outputs,
                activation,
                offset,
            };
            offset += layer.num_params();
            blocks = vec![outputs];
            layers.push(layer);
        }
        Self { layers }
    }

    /// Parameters of all layers.
    pub fn num_params(&self) -> usize {
        self.layers.iter().map(Dense::num_params).sum()
    }

    /// Width of the last layer (None for an empty stack).
    pub fn output_dim(&self) -> Option<usize> {
        self.layers.last().map(|l| l.outputs)
    }

    /// Multiply-accumulates of one forward pass per sample.
    pub fn macs(&self) -> usize {
        self.layers.iter().map(Dense::macs).sum()
    }

    /// Buffers for batches of `batch` samples, in f32.
    pub fn buffers<T: Real>(&self, batch: usize) -> MlpBuffers<T> {
        self.buffers_at(batch, Precision::F32)
    }

    /// Buffers for batches of `batch` samples whose large products run at `precision`.
    pub fn buffers_at<T: Real>(&self, batch: usize, precision: Precision) -> MlpBuffers<T> {
        let sized = |l: &Dense| AlignedVec::zeros(l.outputs * batch);
        MlpBuffers {
            batch,
            acts: self.layers.iter().map(sized).collect(),
            grads: self.layers.iter().map(sized).collect(),
            products: Products::new(precision),
        }
    }

    /// Forward pass of a batch; the result is [`MlpBuffers::output`].
    pub fn forward<'w, T: Real>(
        &self,
        weights: impl Into<Weights<'w, T>>,
        inputs: &[&[T]],
        buf: &mut MlpBuffers<T>,
    ) {
        let weights = weights.into();
        let MlpBuffers {
            batch,
            acts,
            products,
            ..
        } = buf;
        for (i, layer) in self.layers.iter().enumerate() {
            let (done, rest) = acts.split_at_mut(i);
            let y = &mut rest[0];
            match done.last() {
                None => layer.forward(weights, inputs, y, *batch, products),
                Some(prev) => layer.forward(weights, &[prev], y, *batch, products),
            }
        }
    }

    /// Backward pass after [`forward`](Self::forward) with the same inputs, from the gradient
    /// the caller wrote into [`MlpBuffers::output_grad_mut`]. Parameter gradients go to `grads`
    /// when given; dL/d(input block k) to `input_grads[k]` when that is `Some`.
    pub fn backward<'w, T: Real>(
        &self,
        weights: impl Into<Weights<'w, T>>,
        inputs: &[&[T]],
        buf: &mut MlpBuffers<T>,
        mut grads: Option<&mut [T]>,
        input_grads: &mut [Option<&mut [T]>],
    ) {
        let w = weights.into();
        let MlpBuffers {
            batch,
            acts,
            grads: dys,
            products,
        } = buf;
        let (batch, p) = (*batch, products);
        for (i, layer) in self.layers.iter().enumerate().rev() {
            let g = grads.as_deref_mut();
            let (below, here) = dys.split_at_mut(i);
            let dy = &mut here[0];
            if i == 0 {
                layer.backward(w, inputs, &acts[0], dy, g, input_grads, batch, p);
            } else {
                let x = &acts[i - 1];
                let mut dx = [Some(&mut below[i - 1][..])];
                layer.backward(w, &[x], &acts[i], dy, g, &mut dx, batch, p);
            }
        }
    }
}

impl<T: Real> MlpBuffers<T> {
    /// How these buffers' passes compute their products.
    pub fn products(&self) -> &Products {
        &self.products
    }

    /// Output of the last forward pass (`outputs x batch`).
    pub fn output(&self) -> &[T] {
        self.acts.last().expect("an MLP has at least one layer")
    }

    /// The output of the last forward pass together with the gradient slot of that output.
    pub fn output_and_grad_mut(&mut self) -> (&[T], Option<&mut [T]>) {
        let out = self.acts.last().expect("an MLP has at least one layer");
        (out, self.grads.last_mut().map(|g| &mut g[..]))
    }

    /// Where the caller writes dL/d(output) before a backward pass.
    pub fn output_grad_mut(&mut self) -> &mut [T] {
        self.grads
            .last_mut()
            .expect("an MLP has at least one layer")
    }
}
