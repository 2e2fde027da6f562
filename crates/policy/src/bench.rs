//! Training-step throughput of the BC networks (the numbers `bench/train_vs_pytorch.sh` sets
//! beside PyTorch's): random data resident on the device, a random minibatch per step, forward,
//! loss, backward and the [`AdamW`] update, exactly as the trainers run them.

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn, nn::Module};

use crate::conv::ConvPath;
use crate::dpfm::UnetVelocity;
use crate::flow::flow_loss;
use crate::mlp::{Mlp, MlpConfig};
use crate::optim::{AdamW, AdamWConfig};
use crate::unet::{Unet1d, UnetConfig};

/// Which network to time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum BenchNet {
    /// MLP-BC: (B, D) → (B, 7), MSE.
    Mlp(MlpConfig),
    /// DPFM U-Net on chunks of `horizon`: flow-matching loss.
    Unet {
        /// U-Net shape.
        unet: UnetConfig,
        /// Chunk horizon H.
        horizon: usize,
        /// How the convolutions are computed.
        conv: ConvPath,
    },
}

/// Result of [`bench_train`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainBenchReport {
    /// Network.
    pub net: BenchNet,
    /// Input (conditioning) dimension.
    pub input_dim: usize,
    /// Minibatch size.
    pub batch: usize,
    /// Timed steps.
    pub steps: usize,
    /// libtorch threads.
    pub threads: usize,
    /// Trainable parameters.
    pub parameters: usize,
    /// Training steps per second.
    pub steps_per_second: f64,
    /// Milliseconds per step.
    pub ms_per_step: f64,
    /// Training GFLOP per step (3 × forward, convolutions and linear layers; U-Net only).
    pub gflop_per_step: Option<f64>,
    /// Milliseconds to sample one chunk at batch 1 with 20 Euler steps (U-Net only).
    pub chunk_ms_i20: Option<f64>,
}

/// Times `steps` training steps (after `warmup` untimed ones) of `net` at batch `batch`.
pub fn bench_train(
    net: &BenchNet,
    input_dim: usize,
    batch: usize,
    steps: usize,
    warmup: usize,
    threads: usize,
) -> TrainBenchReport {
    tch::set_num_threads(threads.max(1) as i32);
    tch::manual_seed(0);
    let dev = Device::Cpu;
    let vs = nn::VarStore::new(dev);
    let pool = 8192i64;
    let x = Tensor::randn([pool, input_dim as i64], (Kind::Float, dev));
    let mut sample: Option<Box<dyn Fn()>> = None;
    let mut step: Box<dyn FnMut(&Tensor) -> Tensor> = match net {
        BenchNet::Mlp(cfg) => {
            let m = Mlp::new(&vs.root(), input_dim, 7, cfg);
            let y = Tensor::rand([pool, 7], (Kind::Float, dev)) * 2.0 - 1.0;
            let x = x.shallow_clone();
            Box::new(move |idx| {
                m.forward(&x.index_select(0, idx)).mse_loss(&y.index_select(0, idx), tch::Reduction::Mean)
            })
        }
        BenchNet::Unet { unet, horizon, conv } => {
            let m = std::rc::Rc::new(Unet1d::new(&vs.root(), 7, input_dim, unet));
            let conv = *conv;
            let (m2, h, d) = (m.clone(), *horizon as i64, input_dim as i64);
            sample = Some(Box::new(move || {
                let a0 = Tensor::randn([1, h, 7], (Kind::Float, dev));
                let _ = tch::no_grad(|| {
                    crate::flow::euler_sample(
                        &UnetVelocity(m2.as_ref(), conv),
                        &a0,
                        &Tensor::zeros([1, d], (Kind::Float, dev)),
                        20,
                    )
                });
            }));
            let y = Tensor::rand([pool, *horizon as i64, 7], (Kind::Float, dev)) * 2.0 - 1.0;
            let mask = Tensor::ones([batch as i64, *horizon as i64], (Kind::Float, dev));
            let x = x.shallow_clone();
            Box::new(move |idx| {
                let a1 = y.index_select(0, idx);
                let tau = Tensor::rand([batch as i64], (Kind::Float, dev));
                flow_loss(
                    &UnetVelocity(m.as_ref(), conv),
                    &a1,
                    &mask,
                    &x.index_select(0, idx),
                    &a1.randn_like(),
                    &tau,
                )
            })
        }
    };
    let mut opt = AdamW::new(&vs, AdamWConfig::default());
    let mut run = |n: usize| {
        for _ in 0..n {
            let idx = Tensor::randint(pool, [batch as i64], (Kind::Int64, dev));
            let loss = step(&idx);
            opt.backward_step(&loss, 1e-3);
            let _ = loss.double_value(&[]);
        }
    };
    run(warmup);
    let t = std::time::Instant::now();
    run(steps);
    let secs = t.elapsed().as_secs_f64();
    let chunk_ms_i20 = sample.map(|f| {
        f();
        let t = std::time::Instant::now();
        (0..20).for_each(|_| f());
        1e3 * t.elapsed().as_secs_f64() / 20.0
    });
    TrainBenchReport {
        net: net.clone(),
        input_dim,
        batch,
        steps,
        threads,
        parameters: vs.variables().values().map(|t| t.numel()).sum(),
        steps_per_second: steps as f64 / secs,
        ms_per_step: 1e3 * secs / steps as f64,
        gflop_per_step: match net {
            BenchNet::Unet { unet, horizon, .. } => {
                Some(3.0 * batch as f64 * unet.forward_flops(7, input_dim, *horizon) / 1e9)
            }
            BenchNet::Mlp(_) => None,
        },
        chunk_ms_i20,
    }
}
