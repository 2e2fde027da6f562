//! Writing a dataset: demos in a fixed order into a temporary file, renamed into place by
//! [`DemoWriter::finish`]. Object timestamps are off everywhere, so the same demos give the same
//! bytes. A writer dropped before `finish` removes its temporary file.

use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;
use ndarray::{Array1, ArrayView, Dimension};
use wiresort_env::Rng;

use crate::demo::Demo;
use crate::error::DatasetError;
use crate::schema::{DatasetMeta, SCHEMA, SCHEMA_VERSION};

/// gzip level of every array.
const DEFLATE_LEVEL: u8 = 4;
/// Fraction of demos in `/mask/valid`.
pub const VALID_FRACTION: f64 = 0.1;

/// Streams demos into a new dataset file.
pub struct DemoWriter {
    file: Option<hdf5::File>,
    data: hdf5::Group,
    tmp: Option<wiresort_io::TempPath>,
    seed: u64,
    names: Vec<String>,
    total: u64,
    /// The observation fields each demo's `obs`/`next_obs` group holds.
    fields: wiresort_env::ObsLayout,
}

fn h5err(path: &Path, context: impl Into<String>) -> impl FnOnce(hdf5::Error) -> DatasetError {
    let path = path.to_path_buf();
    let context = context.into();
    move |e| DatasetError::Hdf5 { path, context, message: e.to_string() }
}

fn vlen(path: &Path, s: &str) -> Result<VarLenUnicode, DatasetError> {
    s.parse::<VarLenUnicode>().map_err(|e| DatasetError::Invalid {
        path: path.to_path_buf(),
        object: "string attribute".into(),
        reason: e.to_string(),
    })
}

/// Writes a string attribute.
pub(crate) fn write_str_attr(
    loc: &hdf5::Location,
    path: &Path,
    name: &str,
    value: &str,
) -> Result<(), DatasetError> {
    let v = vlen(path, value)?;
    loc.new_attr::<VarLenUnicode>()
        .create(name)
        .and_then(|a| a.write_scalar(&v))
        .map_err(h5err(path, format!("writing attribute {name}")))
}

fn write_attr<T: hdf5::H5Type>(
    loc: &hdf5::Location,
    path: &Path,
    name: &str,
    value: &T,
) -> Result<(), DatasetError> {
    loc.new_attr::<T>()
        .create(name)
        .and_then(|a| a.write_scalar(value))
        .map_err(h5err(path, format!("writing attribute {name}")))
}

fn write_array<'a, T: hdf5::H5Type, D: Dimension>(
    g: &hdf5::Group,
    path: &Path,
    name: &str,
    a: ArrayView<'a, T, D>,
) -> Result<(), DatasetError> {
    let mut b = g.new_dataset_builder();
    if !a.is_empty() {
        b = b.deflate(DEFLATE_LEVEL);
    }
    b.with_data(a).create(name).map(|_| ()).map_err(h5err(path, format!("writing dataset {name}")))
}

impl DemoWriter {
    /// Starts a dataset at `path` (written to a temporary file beside it until `finish`).
    pub fn create(path: &Path, meta: &DatasetMeta) -> Result<Self, DatasetError> {
        let guard = wiresort_io::TempPath::new(path)?;
        let tmp = guard.path().to_path_buf();
        let file = hdf5::File::with_options()
            .with_fcpl(|p| p.obj_track_times(false))
            .create(&tmp)
            .map_err(h5err(&tmp, "creating file"))?;
        let data = file
            .create_group_builder()
            .obj_track_times(false)
            .create("data")
            .map_err(h5err(&tmp, "creating /data"))?;
        let p = tmp.as_path();
        write_str_attr(&data, p, "schema", SCHEMA)?;
        write_attr(&data, p, "schema_version", &SCHEMA_VERSION)?;
        write_attr(&data, p, "seed", &meta.seed)?;
        write_str_attr(&data, p, "env_args", &meta.env_args_json())?;
        write_str_attr(&data, p, "env_config_hash", &meta.env_config_hash)?;
        write_str_attr(&data, p, "sim_version", &meta.sim_version)?;
        write_str_attr(&data, p, "oracle_version", &meta.oracle_version)?;
        write_str_attr(&data, p, "order_mode", &meta.order_mode)?;
        write_str_attr(&data, p, "obs_index_map", &meta.obs_layout.to_json().to_string())?;
        write_str_attr(&data, p, "wiresort_version", &meta.wiresort_version)?;
        write_attr(&data, p, "action_noise", &meta.action_noise)?;
        if !meta.rounds.is_empty() {
            let rounds = serde_json::to_string(&meta.rounds).map_err(|e| DatasetError::Invalid {
                path: tmp.clone(),
                object: "/data.rounds".into(),
                reason: e.to_string(),
            })?;
            write_str_attr(&data, p, "rounds", &rounds)?;
        }
        Ok(Self {
            file: Some(file),
            data,
            tmp: Some(guard),
            seed: meta.seed,
            names: Vec::new(),
            total: 0,
            fields: meta.obs_layout.clone(),
        })
    }

    /// Appends the next demo as `/data/demo_<i>`.
    pub fn write(&mut self, demo: &Demo) -> Result<(), DatasetError> {
        let name = format!("demo_{}", self.names.len());
        let tmp = self.tmp.as_ref().expect("temporary file until finish").path().to_path_buf();
        let p = tmp.as_path();
        let g = self
            .data
            .create_group_builder()
            .obj_track_times(false)
            .create(name.as_str())
            .map_err(h5err(p, format!("creating /data/{name}")))?;
        // i64, as robomimic writes it (its index arithmetic on a uint64 wraps around).
        write_attr(&g, p, "num_samples", &(demo.len() as i64))?;
        write_attr(&g, p, "seed", &demo.seed)?;
        write_str_attr(&g, p, "order", &serde_json::to_string(&demo.order).unwrap_or_default())?;
        write_attr(&g, p, "success", &(demo.success as u8))?;
        for (key, rows) in [("obs", &demo.obs), ("next_obs", &demo.next_obs)] {
            self.write_fields(&g, p, &format!("/data/{name}/{key}"), key, rows)?;
        }
        write_array(&g, p, "actions", demo.actions.view())?;
        if let Some(e) = &demo.executed_actions {
            write_array(&g, p, "executed_actions", e.view())?;
        }
        write_array(&g, p, "rewards", demo.rewards.view())?;
        write_array(&g, p, "dones", demo.dones.view())?;
        write_array(&g, p, "success", demo.successes.view())?;
        write_array(&g, p, "phase", demo.phase.view())?;
        write_array(&g, p, "active", demo.active.view())?;
        write_array(&g, p, "states", demo.states.view())?;
        self.total += demo.len() as u64;
        self.names.push(name);
        Ok(())
    }

    /// Writes the (T, D) observations `rows` as the group `key` of `g`: one (T, width) array per
    /// field of the index map, named as the field (robomimic's `obs/<key>` layout).
    fn write_fields(
        &self,
        g: &hdf5::Group,
        p: &std::path::Path,
        object: &str,
        key: &str,
        rows: &ndarray::Array2<f32>,
    ) -> Result<(), DatasetError> {
        let group = g
            .create_group_builder()
            .obj_track_times(false)
            .create(key)
            .map_err(h5err(p, format!("creating {object}")))?;
        for f in self.fields.fields() {
            write_array(
                &group,
                p,
                &f.name,
                rows.slice(ndarray::s![.., f.start..f.end]).as_standard_layout().view(),
            )?;
        }
        Ok(())
    }

    /// Demos written so far.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether no demo was written yet.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Writes `total` and the train/valid masks (a seeded 90/10 split), closes the file and
    /// moves it into place; `existing` says what happens to a file that is already there (with
    /// `Refuse`, one that appeared while this ran is kept and this dataset is kept beside it).
    /// Returns the final path.
    pub fn finish(mut self, existing: wiresort_io::Existing) -> Result<PathBuf, DatasetError> {
        let p = self.tmp.as_ref().expect("temporary file until finish").path().to_path_buf();
        write_attr(&self.data, &p, "total", &self.total)?;
        let file = self.file.take().expect("file is open until finish");
        let mask = file
            .create_group_builder()
            .obj_track_times(false)
            .create("mask")
            .map_err(h5err(&p, "creating /mask"))?;
        let (train, valid) = split(&self.names, self.seed);
        for (key, names) in [("train", train), ("valid", valid)] {
            let v: Array1<VarLenUnicode> = names.iter().map(|n| vlen(&p, n)).collect::<Result<_, _>>()?;
            mask.new_dataset_builder()
                .with_data(v.view())
                .create(key)
                .map_err(h5err(&p, format!("writing /mask/{key}")))?;
        }
        drop(mask);
        file.close().map_err(h5err(&p, "closing"))?;
        Ok(self.tmp.take().expect("temporary file until finish").commit_as(existing)?)
    }
}

impl Drop for DemoWriter {
    fn drop(&mut self) {
        // Close the file before its `TempPath` removes it.
        drop(self.file.take());
    }
}

/// Seeded split of demo names: `VALID_FRACTION` (at least one when there are two or more demos)
/// go to `valid`, both lists in file order.
pub fn split(names: &[String], seed: u64) -> (Vec<String>, Vec<String>) {
    let n = names.len();
    let n_valid = if n >= 2 { ((n as f64 * VALID_FRACTION).round() as usize).max(1) } else { 0 };
    let mut idx: Vec<usize> = (0..n).collect();
    let mut rng = Rng::substream(seed, "split", &[]);
    for i in (1..n).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        idx.swap(i, j);
    }
    let mut valid: Vec<usize> = idx[..n_valid].to_vec();
    valid.sort_unstable();
    let train = (0..n).filter(|i| !valid.contains(i)).map(|i| names[i].clone()).collect();
    (train, valid.into_iter().map(|i| names[i].clone()).collect())
}
