//! Reading a dataset with validation: schema and version, the index map against every demo's
//! shapes, and clear errors naming the file and the object.

use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;
use ndarray::{Array1, Array2};
use wiresort_env::{EnvConfig, ObsLayout};

use crate::demo::Demo;
use crate::error::DatasetError;
use crate::schema::{DatasetMeta, OLDEST_READABLE_VERSION, SCHEMA, SCHEMA_VERSION};

/// An open, validated dataset.
pub struct DemoFile {
    path: PathBuf,
    file: hdf5::File,
    meta: DatasetMeta,
    names: Vec<String>,
    total: u64,
    /// Schema version of the file (1: flat `obs` arrays; 2: `obs/<field>` groups).
    version: u32,
}

impl std::fmt::Debug for DemoFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DemoFile").field("path", &self.path).field("demos", &self.names.len()).finish()
    }
}

impl DemoFile {
    /// Opens `path` and validates its root metadata and the list of demos.
    pub fn open(path: &Path) -> Result<Self, DatasetError> {
        if !path.exists() {
            return Err(DatasetError::Missing { path: path.to_path_buf() });
        }
        let file = hdf5::File::open(path)
            .map_err(|e| DatasetError::Open { path: path.to_path_buf(), message: e.to_string() })?;
        let p = path.to_path_buf();
        let data = file
            .group("data")
            .map_err(|_| DatasetError::MissingObject { path: p.clone(), object: "/data".into() })?;
        let schema = read_str_attr(&data, path, "/data", "schema")
            .map_err(|_| DatasetError::Schema { path: p.clone(), found: "missing".into() })?;
        if schema != SCHEMA {
            return Err(DatasetError::Schema { path: p, found: schema });
        }
        let version: u32 = read_attr(&data, path, "/data", "schema_version")?;
        if !(OLDEST_READABLE_VERSION..=SCHEMA_VERSION).contains(&version) {
            return Err(DatasetError::Version { path: p, found: version, expected: SCHEMA_VERSION });
        }
        let invalid = |object: &str, reason: String| DatasetError::Invalid {
            path: path.to_path_buf(),
            object: object.to_string(),
            reason,
        };
        let env_args: serde_json::Value =
            serde_json::from_str(&read_str_attr(&data, path, "/data", "env_args")?)
                .map_err(|e| invalid("/data.env_args", e.to_string()))?;
        let env_config: EnvConfig = serde_json::from_value(env_args["env_kwargs"].clone())
            .map_err(|e| invalid("/data.env_args.env_kwargs", e.to_string()))?;
        let layout = ObsLayout::for_config(&env_config);
        let map_text = read_str_attr(&data, path, "/data", "obs_index_map")?;
        let map: serde_json::Value =
            serde_json::from_str(&map_text).map_err(|e| invalid("/data.obs_index_map", e.to_string()))?;
        if map != layout.to_json() {
            return Err(invalid(
                "/data.obs_index_map",
                format!("does not match the {}-stick layout of this build", env_config.objects),
            ));
        }
        let meta = DatasetMeta {
            seed: read_attr(&data, path, "/data", "seed")?,
            env_config_hash: read_str_attr(&data, path, "/data", "env_config_hash")?,
            sim_version: read_str_attr(&data, path, "/data", "sim_version")?,
            oracle_version: read_str_attr(&data, path, "/data", "oracle_version")?,
            order_mode: read_str_attr(&data, path, "/data", "order_mode")?,
            wiresort_version: read_str_attr(&data, path, "/data", "wiresort_version")?,
            action_noise: if data.attr("action_noise").is_ok() {
                read_attr(&data, path, "/data", "action_noise")?
            } else {
                0.0
            },
            rounds: if data.attr("rounds").is_ok() {
                serde_json::from_str(&read_str_attr(&data, path, "/data", "rounds")?)
                    .map_err(|e| invalid("/data.rounds", e.to_string()))?
            } else {
                Vec::new()
            },
            obs_layout: layout,
            env_config,
        };
        let total: u64 = read_attr(&data, path, "/data", "total")?;
        let mut names: Vec<String> = data
            .member_names()
            .map_err(|e| DatasetError::Hdf5 {
                path: p.clone(),
                context: "listing /data".into(),
                message: e.to_string(),
            })?
            .into_iter()
            .filter(|n| n.starts_with("demo_"))
            .collect();
        names.sort_by_key(|n| n[5..].parse::<usize>().unwrap_or(usize::MAX));
        Ok(Self { path: p, file, meta, names, total, version })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// File-level metadata.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// Demo names in order (`demo_0`, `demo_1`, ...).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of demos.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the file holds no demo.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Transitions over all demos (`/data.total`).
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Names in `/mask/<key>` (e.g. `train`, `valid`).
    pub fn mask(&self, key: &str) -> Result<Vec<String>, DatasetError> {
        let object = format!("/mask/{key}");
        let ds = self
            .file
            .dataset(&object)
            .map_err(|_| DatasetError::MissingObject { path: self.path.clone(), object: object.clone() })?;
        let v: Vec<VarLenUnicode> = ds.read_raw().map_err(|e| DatasetError::Hdf5 {
            path: self.path.clone(),
            context: format!("reading {object}"),
            message: e.to_string(),
        })?;
        Ok(v.iter().map(|s| s.as_str().to_string()).collect())
    }

    /// Reads the (T, D) observations `key` of the demo group `g`: the flat array of schema 1, or
    /// the group of one (T, width) array per field of schema 2, put side by side in index-map
    /// order.
    fn read_obs(
        &self,
        g: &hdf5::Group,
        object: &str,
        key: &str,
        t: usize,
        d: usize,
    ) -> Result<Array2<f32>, DatasetError> {
        let p = &self.path;
        if self.version == 1 {
            return read_2d(g, p, object, key, t, Some(d));
        }
        let inner = format!("{object}/{key}");
        let group = g
            .group(key)
            .map_err(|_| DatasetError::MissingObject { path: p.clone(), object: inner.clone() })?;
        let mut out = Array2::<f32>::zeros((t, d));
        for f in self.meta.obs_layout.fields() {
            let a: Array2<f32> = read_2d(&group, p, &inner, &f.name, t, Some(f.end - f.start))?;
            out.slice_mut(ndarray::s![.., f.start..f.end]).assign(&a);
        }
        Ok(out)
    }

    /// The file's schema version.
    pub fn schema_version(&self) -> u32 {
        self.version
    }

    /// Reads demo `i` and checks every array's shape against the index map.
    pub fn demo(&self, i: usize) -> Result<Demo, DatasetError> {
        let name = self.names.get(i).ok_or_else(|| DatasetError::Invalid {
            path: self.path.clone(),
            object: "/data".into(),
            reason: format!("demo index {i} out of range (the file has {} demos)", self.names.len()),
        })?;
        let object = format!("/data/{name}");
        let g = self
            .file
            .group(&object)
            .map_err(|_| DatasetError::MissingObject { path: self.path.clone(), object: object.clone() })?;
        let p = &self.path;
        let t: i64 = read_attr(&g, p, &object, "num_samples")?;
        let t = usize::try_from(t).map_err(|_| DatasetError::Invalid {
            path: p.clone(),
            object: format!("{object}.num_samples"),
            reason: format!("{t} is not a length"),
        })?;
        let d = self.meta.obs_layout.dim();
        let order_text = read_str_attr(&g, p, &object, "order")?;
        let order: Vec<usize> = serde_json::from_str(&order_text).map_err(|e| DatasetError::Invalid {
            path: p.clone(),
            object: format!("{object}.order"),
            reason: e.to_string(),
        })?;
        let demo = Demo {
            seed: read_attr(&g, p, &object, "seed")?,
            order,
            success: read_attr::<u8>(&g, p, &object, "success")? != 0,
            obs: self.read_obs(&g, &object, "obs", t, d)?,
            next_obs: self.read_obs(&g, &object, "next_obs", t, d)?,
            actions: read_2d(&g, p, &object, "actions", t, Some(7))?,
            executed_actions: if g.link_exists("executed_actions") {
                Some(read_2d(&g, p, &object, "executed_actions", t, Some(7))?)
            } else {
                None
            },
            rewards: read_1d(&g, p, &object, "rewards", t)?,
            dones: read_1d(&g, p, &object, "dones", t)?,
            successes: read_1d(&g, p, &object, "success", t)?,
            phase: read_1d(&g, p, &object, "phase", t)?,
            active: read_1d(&g, p, &object, "active", t)?,
            states: read_2d(&g, p, &object, "states", t, None)?,
        };
        if let Some(bad) = demo.phase.iter().find(|&&v| v as usize >= wiresort_oracle::Phase::COUNT) {
            return Err(DatasetError::Invalid {
                path: p.clone(),
                object: format!("{object}/phase"),
                reason: format!("label {bad} is not a phase"),
            });
        }
        if let Some(bad) = demo.active.iter().find(|&&v| v as usize >= self.meta.env_config.objects) {
            return Err(DatasetError::Invalid {
                path: p.clone(),
                object: format!("{object}/active"),
                reason: format!("stick {bad} does not exist"),
            });
        }
        Ok(demo)
    }
}

/// Reads a string attribute.
pub(crate) fn read_str_attr(
    loc: &hdf5::Location,
    path: &Path,
    object: &str,
    name: &str,
) -> Result<String, DatasetError> {
    let a = loc.attr(name).map_err(|_| DatasetError::MissingObject {
        path: path.to_path_buf(),
        object: format!("{object}.{name}"),
    })?;
    let v: VarLenUnicode = a.read_scalar().map_err(|e| DatasetError::Invalid {
        path: path.to_path_buf(),
        object: format!("{object}.{name}"),
        reason: format!("not a string: {e}"),
    })?;
    Ok(v.as_str().to_string())
}

fn read_attr<T: hdf5::H5Type>(
    loc: &hdf5::Location,
    path: &Path,
    object: &str,
    name: &str,
) -> Result<T, DatasetError> {
    let a = loc.attr(name).map_err(|_| DatasetError::MissingObject {
        path: path.to_path_buf(),
        object: format!("{object}.{name}"),
    })?;
    a.read_scalar().map_err(|e| DatasetError::Invalid {
        path: path.to_path_buf(),
        object: format!("{object}.{name}"),
        reason: e.to_string(),
    })
}

fn open_ds(g: &hdf5::Group, path: &Path, object: &str, name: &str) -> Result<hdf5::Dataset, DatasetError> {
    g.dataset(name).map_err(|_| DatasetError::MissingObject {
        path: path.to_path_buf(),
        object: format!("{object}/{name}"),
    })
}

/// Reads `object/name`, checking its shape against `expected` (`None`: any length on that axis).
fn read_array<T: hdf5::H5Type, D: ndarray::Dimension>(
    g: &hdf5::Group,
    path: &Path,
    object: &str,
    name: &str,
    expected: &[Option<usize>],
) -> Result<ndarray::Array<T, D>, DatasetError> {
    let ds = open_ds(g, path, object, name)?;
    let shape = ds.shape();
    let ok =
        shape.len() == expected.len() && shape.iter().zip(expected).all(|(s, e)| e.is_none_or(|e| *s == e));
    let invalid = |reason: String| DatasetError::Invalid {
        path: path.to_path_buf(),
        object: format!("{object}/{name}"),
        reason,
    };
    if !ok {
        let want: Vec<String> = expected.iter().map(|e| e.map_or("S".into(), |v| v.to_string())).collect();
        return Err(invalid(format!("shape {shape:?}, expected ({})", want.join(", "))));
    }
    ds.read::<T, D>().map_err(|e| invalid(format!("unreadable (truncated or wrong type): {e}")))
}

fn read_2d<T: hdf5::H5Type>(
    g: &hdf5::Group,
    path: &Path,
    object: &str,
    name: &str,
    rows: usize,
    cols: Option<usize>,
) -> Result<Array2<T>, DatasetError> {
    read_array(g, path, object, name, &[Some(rows), cols])
}

fn read_1d<T: hdf5::H5Type>(
    g: &hdf5::Group,
    path: &Path,
    object: &str,
    name: &str,
    rows: usize,
) -> Result<Array1<T>, DatasetError> {
    read_array(g, path, object, name, &[Some(rows)])
}
