//! libtorch links, runs on the CPU, and autograd works: one gradient step on a tiny
//! least-squares problem moves the parameter the way the analytic gradient says.

use tch::{Device, Kind, Tensor};

#[test]
fn one_autograd_step_follows_the_analytic_gradient() {
    tch::manual_seed(0);
    let x = Tensor::from_slice(&[1.0f32, 2.0, 3.0]).to_device(Device::Cpu);
    let y = Tensor::from_slice(&[2.0f32, 4.0, 6.0]);
    let w = Tensor::from_slice(&[0.5f32]).set_requires_grad(true);
    // loss = mean((w·x − y)²); d loss / dw = mean(2·(w·x − y)·x) = 2·(0.5 − 2)·14/3 = −14.
    let loss = (&w * &x - &y).pow_tensor_scalar(2).mean(Kind::Float);
    loss.backward();
    let grad = w.grad().double_value(&[0]);
    assert!((grad + 14.0).abs() < 1e-5, "gradient {grad}");
    let lr = 0.01;
    let stepped = tch::no_grad(|| &w - w.grad() * lr).double_value(&[0]);
    assert!((stepped - (0.5 + 14.0 * lr)).abs() < 1e-6);
    let new_loss = (Tensor::from_slice(&[stepped as f32]) * &x - &y)
        .pow_tensor_scalar(2)
        .mean(Kind::Float)
        .double_value(&[]);
    assert!(new_loss < loss.double_value(&[]), "a gradient step lowers the loss");
}
