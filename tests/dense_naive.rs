//! Dense layers against naive loops, at shapes below and above nalgebra's GEMM threshold.

use auvtrack::nn::{Activation, Dense, Products, Weights};

fn naive_forward(layer: &Dense, p: &[f64], x: &[f64], batch: usize) -> Vec<f64> {
    let (o, i) = (layer.outputs, layer.inputs());
    let mut y = vec![0.0; o * batch];
    for b in 0..batch {
        for r in 0..o {
            let mut z = p[layer.offset + o * i + r];
            for c in 0..i {
                z += p[layer.offset + r + o * c] * x[c + i * b];
            }
            y[r + o * b] = match layer.activation {
                Activation::Relu => z.max(0.0),
                Activation::Tanh => z.tanh(),
                Activation::Linear => z,
            };
        }
    }
    y
}

#[test]
fn forward_and_backward_match_naive_loops() {
    for (o, i, batch) in [(6, 4, 5), (3, 2, 7), (9, 8, 12), (1, 6, 3), (7, 1, 9)] {
        let layer = Dense {
            input_blocks: vec![i],
            outputs: o,
            activation: Activation::Tanh,
            offset: 3,
        };
        let n = 3 + layer.num_params();
        let p: Vec<f64> = (0..n)
            .map(|k| ((k * 37 % 17) as f64 - 8.0) / 10.0)
            .collect();
        let x: Vec<f64> = (0..i * batch)
            .map(|k| ((k * 13 % 11) as f64 - 5.0) / 7.0)
            .collect();
        let mut y = vec![0.0; o * batch];
        let mut products = Products::default();
        layer.forward(Weights::from(&p), &[&x], &mut y, batch, &mut products);
        let want = naive_forward(&layer, &p, &x, batch);
        for (a, b) in y.iter().zip(&want) {
            assert!((a - b).abs() < 1e-12, "forward {o}x{i}x{batch}");
        }
        let mut dy: Vec<f64> = (0..o * batch).map(|k| (k % 5) as f64 - 2.0).collect();
        let dy0 = dy.clone();
        let mut g = vec![0.0; n];
        let mut dx = vec![0.0; i * batch];
        layer.backward(
            Weights::from(&p),
            &[&x],
            &y,
            &mut dy,
            Some(&mut g),
            &mut [Some(&mut dx)],
            batch,
            &mut products,
        );
        // Naive: dz = dy (1 - y^2); dW = dz x^T; db = sum dz; dx = W^T dz.
        let dz: Vec<f64> = dy0.iter().zip(&y).map(|(d, v)| d * (1.0 - v * v)).collect();
        for r in 0..o {
            for c in 0..i {
                let s: f64 = (0..batch).map(|b| dz[r + o * b] * x[c + i * b]).sum();
                assert!((g[3 + r + o * c] - s).abs() < 1e-12, "dW {o}x{i}x{batch}");
            }
            let s: f64 = (0..batch).map(|b| dz[r + o * b]).sum();
            assert!((g[3 + o * i + r] - s).abs() < 1e-12, "db");
        }
        for c in 0..i {
            for b in 0..batch {
                let s: f64 = (0..o).map(|r| p[3 + r + o * c] * dz[r + o * b]).sum();
                assert!((dx[c + i * b] - s).abs() < 1e-12, "dx {o}x{i}x{batch}");
            }
        }
    }
}
