//! The critic Q(s, a): a state branch and an action branch, concatenated, then joint layers
//! and a linear output. Either branch may be empty, which gives concat(s, a) -> joint.

use crate::env::{ACTION_DIM, STATE_DIM};
use crate::nn::{Activation, Mlp, MlpBuffers, Precision, Real, Weights};

/// The critic's three stacks, laid out in one parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Critic {
    state: Mlp,
    action: Mlp,
    head: Mlp,
}

/// Buffers of one critic pass for one batch size.
#[derive(Debug, Clone)]
pub struct CriticBuffers<T> {
    state: MlpBuffers<T>,
    action: MlpBuffers<T>,
    head: MlpBuffers<T>,
}

impl Critic {
    /// A critic with the given hidden widths.
    pub fn new(state_hidden: &[usize], action_hidden: &[usize], joint_hidden: &[usize]) -> Self {
        let relu = Activation::Relu;
        let state = Mlp::new(vec![STATE_DIM], state_hidden, relu, None, 0);
        let action = Mlp::new(
            vec![ACTION_DIM],
            action_hidden,
            relu,
            None,
            state.num_params(),
        );
        let blocks = vec![
            state.output_dim().unwrap_or(STATE_DIM),
            action.output_dim().unwrap_or(ACTION_DIM),
        ];
        let offset = state.num_params() + action.num_params();
        let head = Mlp::new(
            blocks,
            joint_hidden,
            relu,
            Some((1, Activation::Linear)),
            offset,
        );
        Self {
            state,
            action,
            head,
        }
    }

    /// Every layer, for initialisation; the last one is the output layer.
    pub fn layers(&self) -> impl Iterator<Item = &crate::nn::Dense> {
        self.state
            .layers
            .iter()
            .chain(&self.action.layers)
            .chain(&self.head.layers)
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.state.num_params() + self.action.num_params() + self.head.num_params()
    }

    /// Multiply-accumulates of one forward pass per sample.
    pub fn macs(&self) -> usize {
        self.state.macs() + self.action.macs() + self.head.macs()
    }

    /// Multiply-accumulates per sample of a forward pass, a backward pass to every parameter,
    /// and a backward pass to the action only: `(forward, params_backward, action_backward)`.
    pub fn macs_per_sample(&self) -> (usize, usize, usize) {
        // Input gradients of every layer but the first of a stack.
        let inner = |m: &Mlp| m.macs() - m.layers.first().map_or(0, |l| l.macs());
        let joint = &self.head.layers[0];
        let block = |k: usize| joint.outputs * joint.input_blocks[k];
        let to_state = if self.state.layers.is_empty() {
            0
        } else {
            block(0)
        };
        let to_action = if self.action.layers.is_empty() {
            0
        } else {
            block(1)
        };
        let forward = self.macs();
        let params = forward
            + inner(&self.head)
            + to_state
            + to_action
            + inner(&self.state)
            + inner(&self.action);
        // To the action: the head's inner layers, its action block, the whole action branch.
        let action = inner(&self.head) + block(1) + self.action.macs();
        (forward, params, action)
    }

    /// Buffers for batches of `batch`, in f32.
    pub fn buffers<T: Real>(&self, batch: usize) -> CriticBuffers<T> {
        self.buffers_at(batch, Precision::F32)
    }

    /// Buffers for batches of `batch` whose large products run at `precision`.
    pub fn buffers_at<T: Real>(&self, batch: usize, precision: Precision) -> CriticBuffers<T> {
        CriticBuffers {
            state: self.state.buffers_at(batch, precision),
            action: self.action.buffers_at(batch, precision),
            head: self.head.buffers_at(batch, precision),
        }
    }

    /// Q(s, a) for a batch; the values are [`CriticBuffers::q`].
    pub fn forward<'w, T: Real>(
        &self,
        p: impl Into<Weights<'w, T>>,
        s: &[T],
        a: &[T],
        buf: &mut CriticBuffers<T>,
    ) {
        let p = p.into();
        if !self.state.layers.is_empty() {
            self.state.forward(p, &[s], &mut buf.state);
        }
        if !self.action.layers.is_empty() {
            self.action.forward(p, &[a], &mut buf.action);
        }
        let hs = if self.state.layers.is_empty() {
            s
        } else {
            buf.state.output()
        };
        let ha = if self.action.layers.is_empty() {
            a
        } else {
            buf.action.output()
        };
        self.head.forward(p, &[hs, ha], &mut buf.head);
    }

    /// Gradients of all parameters into `grads`, after [`forward`](Self::forward) with the same
    /// inputs and with dL/dQ written into [`CriticBuffers::q_grad_mut`].
    pub fn backward_params<'w, T: Real>(
        &self,
        p: impl Into<Weights<'w, T>>,
        s: &[T],
        a: &[T],
        buf: &mut CriticBuffers<T>,
        grads: &mut [T],
    ) {
        let p = p.into();
        let CriticBuffers {
            state,
            action,
            head,
        } = buf;
        let has_state = !self.state.layers.is_empty();
        let has_action = !self.action.layers.is_empty();
        let (hs, ds) = if has_state {
            state.output_and_grad_mut()
        } else {
            (s, None)
        };
        let (ha, da) = if has_action {
            action.output_and_grad_mut()
        } else {
            (a, None)
        };
        self.head
            .backward(p, &[hs, ha], head, Some(&mut *grads), &mut [ds, da]);
        if has_state {
            self.state
                .backward(p, &[s], state, Some(&mut *grads), &mut [None]);
        }
        if has_action {
            self.action
                .backward(p, &[a], action, Some(&mut *grads), &mut [None]);
        }
    }

    /// dQ/da into `da` (`2 x batch`), without parameter gradients, after
    /// [`forward`](Self::forward) with the same inputs and dL/dQ in [`CriticBuffers::q_grad_mut`].
    pub fn backward_action<'w, T: Real>(
        &self,
        p: impl Into<Weights<'w, T>>,
        s: &[T],
        a: &[T],
        buf: &mut CriticBuffers<T>,
        da: &mut [T],
    ) {
        let p = p.into();
        let CriticBuffers {
            state,
            action,
            head,
        } = buf;
        let hs = if self.state.layers.is_empty() {
            s
        } else {
            state.output()
        };
        if self.action.layers.is_empty() {
            self.head
                .backward(p, &[hs, a], head, None, &mut [None, Some(da)]);
        } else {
            let (ha, dha) = action.output_and_grad_mut();
            self.head
                .backward(p, &[hs, ha], head, None, &mut [None, dha]);
            self.action.backward(p, &[a], action, None, &mut [Some(da)]);
        }
    }
}

impl<T: Real> CriticBuffers<T> {
    /// How many bf16 products of these buffers used packed weights instead of packing them.
    pub fn packs_used(&self) -> u64 {
        [&self.state, &self.action, &self.head]
            .iter()
            .map(|b| b.products().packs_used())
            .sum()
    }

    /// Q of the last forward pass (`1 x batch`).
    pub fn q(&self) -> &[T] {
        self.head.output()
    }

    /// Where the caller writes dL/dQ before a backward pass.
    pub fn q_grad_mut(&mut self) -> &mut [T] {
        self.head.output_grad_mut()
    }
}
