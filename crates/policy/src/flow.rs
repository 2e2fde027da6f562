//! Conditional flow matching on the linear path (rectified flow) and its Euler sampler.
//!
//! Path a_τ = (1 − τ)·a₀ + τ·a₁ with a₀ ~ N(0, I) and a₁ a data chunk; the target velocity is
//! u = a₁ − a₀, τ ~ U(0, 1), and the loss is the (masked) mean squared error of the predicted
//! velocity. Sampling integrates da/dτ = v(a, τ) from τ = 0 to 1 with I Euler steps.

use tch::{Kind, Tensor};

/// A velocity field v(a_τ (B, H, A), τ (B), cond (B, C)) → (B, H, A).
pub trait Velocity {
    /// Evaluates the field.
    fn velocity(&self, a: &Tensor, tau: &Tensor, cond: &Tensor) -> Tensor;
}

/// Flow-matching loss of `v` on data chunks `a1` (B, H, A) with step mask `mask` (B, H) (1 =
/// real step, 0 = padding), noise `a0` (B, H, A) and flow times `tau` (B). Mean over the masked
/// elements; a scalar.
pub fn flow_loss(
    v: &dyn Velocity,
    a1: &Tensor,
    mask: &Tensor,
    cond: &Tensor,
    a0: &Tensor,
    tau: &Tensor,
) -> Tensor {
    let t = tau.view([-1, 1, 1]);
    let at = a0 * (1.0 - &t) + a1 * &t;
    let target = a1 - a0;
    let err = (v.velocity(&at, tau, cond) - target).square(); // (B, H, A)
    let m = mask.unsqueeze(-1).to_kind(err.kind());
    let count = m.sum(Kind::Float) * a1.size()[2] as f64;
    (err * m).sum(Kind::Float) / count.clamp_min(1.0)
}

/// Euler integration of `v` from noise `a0` (B, H, A) over `steps` steps: the sampled chunk.
pub fn euler_sample(v: &dyn Velocity, a0: &Tensor, cond: &Tensor, steps: usize) -> Tensor {
    let b = a0.size()[0];
    let dt = 1.0 / steps.max(1) as f64;
    let mut a = a0.shallow_clone();
    for k in 0..steps.max(1) {
        let tau = Tensor::full([b], k as f64 * dt, (Kind::Float, a0.device()));
        a = &a + v.velocity(&a, &tau, cond) * dt;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, nn, nn::Module, nn::OptimizerConfig};

    /// The exact velocity field of a single data point a₁ = c: u(a, τ) = (c − a)/(1 − τ).
    struct ToPoint(f64);

    impl Velocity for ToPoint {
        fn velocity(&self, a: &Tensor, tau: &Tensor, _: &Tensor) -> Tensor {
            (a.neg() + self.0) / (tau.view([-1, 1, 1]).neg() + 1.0)
        }
    }

    #[test]
    fn the_exact_field_has_zero_loss_and_samples_the_point() {
        let f = ToPoint(0.7);
        let a1 = Tensor::full([16, 4, 2], 0.7, (Kind::Float, Device::Cpu));
        let a0 = Tensor::randn([16, 4, 2], (Kind::Float, Device::Cpu));
        let tau = Tensor::rand([16], (Kind::Float, Device::Cpu)) * 0.99;
        let mask = Tensor::ones([16, 4], (Kind::Float, Device::Cpu));
        let cond = Tensor::zeros([16, 1], (Kind::Float, Device::Cpu));
        assert!(flow_loss(&f, &a1, &mask, &cond, &a0, &tau).double_value(&[]) < 1e-9);
        // Euler on the straight path is exact up to the last step's 1/(1 − τ).
        let s = euler_sample(&f, &a0, &cond, 10);
        assert!((s - 0.7).abs().max().double_value(&[]) < 1e-4);
    }

    #[test]
    fn masked_steps_do_not_count() {
        let f = ToPoint(0.0);
        let a1 = Tensor::cat(
            &[
                Tensor::zeros([1, 2, 1], (Kind::Float, Device::Cpu)),
                Tensor::full([1, 2, 1], 9.0, (Kind::Float, Device::Cpu)),
            ],
            1,
        );
        let a0 = Tensor::zeros([1, 4, 1], (Kind::Float, Device::Cpu));
        let tau = Tensor::from_slice(&[0.5f32]);
        let cond = Tensor::zeros([1, 1], (Kind::Float, Device::Cpu));
        let half = Tensor::from_slice(&[1.0f32, 1.0, 0.0, 0.0]).view([1, 4]);
        assert!(flow_loss(&f, &a1, &half, &cond, &a0, &tau).double_value(&[]) < 1e-9);
        let all = Tensor::ones([1, 4], (Kind::Float, Device::Cpu));
        assert!(flow_loss(&f, &a1, &all, &cond, &a0, &tau).double_value(&[]) > 1.0);
    }

    struct Net(nn::Sequential);

    impl Velocity for Net {
        fn velocity(&self, a: &Tensor, tau: &Tensor, _: &Tensor) -> Tensor {
            let x = Tensor::cat(&[a.view([-1, 1]), tau.view([-1, 1])], 1);
            self.0.forward(&x).view([-1, 1, 1])
        }
    }

    /// A 1-D mixture of ±1 (equal weights): a trained sampler puts 40–60 % of its samples in each
    /// mode and almost none between them (a regressor would collapse to 0).
    #[test]
    fn a_trained_sampler_reproduces_both_modes() {
        tch::manual_seed(4);
        let vs = nn::VarStore::new(Device::Cpu);
        let p = vs.root();
        let net = Net(nn::seq()
            .add(nn::linear(&p / "l0", 2, 64, Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(&p / "l1", 64, 64, Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(&p / "l2", 64, 1, Default::default())));
        let mut opt = nn::Adam::default().build(&vs, 3e-3).unwrap();
        let opts = (Kind::Float, Device::Cpu);
        for _ in 0..1500 {
            let a1 = (Tensor::randint(2, [256, 1, 1], (Kind::Int64, Device::Cpu)).to_kind(Kind::Float) * 2.0
                - 1.0)
                + Tensor::randn([256, 1, 1], opts) * 0.05;
            let loss = flow_loss(
                &net,
                &a1,
                &Tensor::ones([256, 1], opts),
                &Tensor::zeros([256, 1], opts),
                &Tensor::randn([256, 1, 1], opts),
                &Tensor::rand([256], opts),
            );
            opt.backward_step(&loss);
        }
        let s = tch::no_grad(|| {
            euler_sample(&net, &Tensor::randn([2000, 1, 1], opts), &Tensor::zeros([2000, 1], opts), 20)
        })
        .view([-1]);
        let frac = |lo: f64, hi: f64| {
            s.ge(lo).logical_and(&s.lt(hi)).to_kind(Kind::Float).mean(Kind::Float).double_value(&[])
        };
        let (neg, pos, mid) = (frac(-1.5, -0.5), frac(0.5, 1.5), frac(-0.3, 0.3));
        assert!((0.4..=0.6).contains(&neg) && (0.4..=0.6).contains(&pos), "modes {neg} / {pos}");
        assert!(mid < 0.05, "{mid} of the samples between the modes");
    }
}
