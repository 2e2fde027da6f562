//! Demonstrations as the trainers see them: per-demo policy inputs (observation, plus the oracle's
//! phase/active one-hots for `obs+phase`), actions and phase labels of one dataset split.

use ndarray::{Array2, Axis, concatenate};
use tch::{Device, Tensor};
use wiresort_dataset::DemoFile;
use wiresort_oracle::{Phase, context_one_hot};

use crate::condition::Condition;
use crate::error::PolicyError;
use crate::normalizer::Normalizer;

/// One split, demo by demo.
#[derive(Debug, Clone)]
pub struct Split {
    /// Policy inputs of each demo, (T_k, D') with D' = `condition.input_dim(D, N)`.
    pub inputs: Vec<Array2<f32>>,
    /// Expert actions of each demo, (T_k, 7).
    pub actions: Vec<Array2<f32>>,
    /// Oracle phase index of each step of each demo, (T_k).
    pub phases: Vec<Vec<u8>>,
}

fn invalid(e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Invalid(e.to_string())
}

/// The demo `name` of `f`, which a mask of `f` lists (an error names the file if it is absent).
pub fn masked_demo(f: &DemoFile, name: &str) -> Result<wiresort_dataset::Demo, PolicyError> {
    let i = f.names().iter().position(|n| n == name).ok_or_else(|| {
        PolicyError::Invalid(format!("{}: mask names {name}, which is not in /data", f.path().display()))
    })?;
    Ok(f.demo(i)?)
}

impl Split {
    /// Loads the demos `names` of `f`.
    pub fn load(f: &DemoFile, names: &[String], cond: Condition) -> Result<Self, PolicyError> {
        let sticks = f.meta().env_config.objects;
        let mut s = Split { inputs: Vec::new(), actions: Vec::new(), phases: Vec::new() };
        for name in names {
            let d = masked_demo(f, name)?;
            let x = match cond {
                Condition::Obs => d.obs.clone(),
                Condition::ObsPhase => {
                    let ctx: Vec<f32> = d
                        .phase
                        .iter()
                        .zip(&d.active)
                        .flat_map(|(&p, &a)| {
                            context_one_hot(Phase::from_index(p).expect("validated"), a as usize, sticks)
                        })
                        .collect();
                    let ctx =
                        Array2::from_shape_vec((d.len(), Phase::COUNT + sticks), ctx).map_err(invalid)?;
                    concatenate(Axis(1), &[d.obs.view(), ctx.view()]).map_err(invalid)?
                }
            };
            s.inputs.push(x);
            s.actions.push(d.actions.clone());
            s.phases.push(d.phase.to_vec());
        }
        if s.inputs.is_empty() {
            return Err(PolicyError::Invalid(format!("{}: the split is empty", f.path().display())));
        }
        Ok(s)
    }

    /// The training split and the validation split (the training split again when the dataset
    /// has no validation demos).
    pub fn train_valid(f: &DemoFile, cond: Condition) -> Result<(Self, Self), PolicyError> {
        let train = Self::load(f, &f.mask("train")?, cond)?;
        let valid_names = f.mask("valid")?;
        let valid = if valid_names.is_empty() { train.clone() } else { Self::load(f, &valid_names, cond)? };
        Ok((train, valid))
    }

    /// All inputs stacked, (ΣT_k, D').
    pub fn flat_inputs(&self) -> Result<Array2<f32>, PolicyError> {
        stack(&self.inputs)
    }

    /// All actions stacked, (ΣT_k, 7).
    pub fn flat_actions(&self) -> Result<Array2<f32>, PolicyError> {
        stack(&self.actions)
    }
}

fn stack(v: &[Array2<f32>]) -> Result<Array2<f32>, PolicyError> {
    let views: Vec<_> = v.iter().map(|a| a.view()).collect();
    concatenate(Axis(0), &views).map_err(invalid)
}

/// `a` (R, C) normalised row by row with `norm`, as an (R, C) float tensor on `device`.
pub fn normalized_tensor(a: &Array2<f32>, norm: &Normalizer, device: Device) -> Tensor {
    let mut v = a.as_standard_layout().into_owned();
    for mut row in v.rows_mut() {
        norm.normalize(row.as_slice_mut().expect("standard layout"));
    }
    Tensor::from_slice(v.as_slice().expect("standard layout"))
        .reshape([a.nrows() as i64, a.ncols() as i64])
        .to_device(device)
}
