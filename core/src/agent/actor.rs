//! The deterministic policy network mu(s), usable on its own as a [`Policy`].

use rand::Rng;

use crate::env::{Policy, State, ACTION_DIM, STATE_DIM};
use crate::nn::{Activation, Mlp, MlpBuffers, Real};

/// The actor's layers (hidden ReLU, tanh output).
pub fn actor_net(hidden: &[usize]) -> Mlp {
    Mlp::new(
        vec![STATE_DIM],
        hidden,
        Activation::Relu,
        Some((ACTION_DIM, Activation::Tanh)),
        0,
    )
}

/// A trained (or training) actor with its parameters and single-state buffers.
#[derive(Debug, Clone)]
pub struct Actor<T: Real = f32> {
    /// Layers.
    pub net: Mlp,
    /// Parameters, in the layers' layout.
    pub params: Vec<T>,
    single: MlpBuffers<T>,
}

impl<T: Real> Actor<T> {
    /// An actor of layers `net` with parameters `params`.
    pub fn new(net: Mlp, params: Vec<T>) -> Self {
        assert_eq!(
            params.len(),
            net.num_params(),
            "parameter count does not fit the actor"
        );
        let single = net.buffers(1);
        Self {
            net,
            params,
            single,
        }
    }

    /// mu(s), the deterministic action in [-1, 1]^2.
    pub fn action(&mut self, state: &State) -> [f64; 2] {
        let x: [T; STATE_DIM] = state.map(T::of_f64);
        self.net.forward(&self.params, &[&x], &mut self.single);
        let out = self.single.output();
        [out[0].as_f64(), out[1].as_f64()]
    }
}

impl<T: Real> Policy for Actor<T> {
    fn act(&mut self, state: &State, _rng: &mut dyn Rng) -> [f64; 2] {
        self.action(state)
    }
}
