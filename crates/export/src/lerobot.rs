//! A wiresort dataset as a LeRobotDataset v3.0 directory (see the crate docs for the layout).
//!
//! Every row of the data tables is one control step of a demo: `observation.state` (D,) is the
//! observation before the action, named by the observation index map (`eef_pos[0]`, …),
//! `action` (7,) the expert's label, `next.reward`, `next.done` and `next.success` what the step
//! gave, `phase` and `active_object` the expert's phase label and the object it worked on.
//! `observation.images.CAM` (H, W, 3) is the stored simulator state before the action, rendered
//! from the task's camera `CAM`. Timestamps are `frame_index / 20` s (the control rate).

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use serde_json::{Value, json};
use wiresort_dataset::DemoFile;
use wiresort_env::ACTION_NAMES;
use wiresort_io::{Existing, OutputError, TempPath};
use wiresort_sim::CONTROL_HZ;

use crate::error::ExportError;
use crate::stats::{ImageStats, VectorStats};
use crate::table::{bools, f32_vectors, f32s, f64s, i64s, string_lists, strings, u64s, write_parquet};
pub use crate::video::VideoCodec;

/// The LeRobotDataset format version written.
pub const CODEBASE_VERSION: &str = "v3.0";
/// Files per chunk directory (LeRobot's default).
const CHUNK_SIZE: usize = 1000;
/// A data file is closed after the episode that takes it past this size (LeRobot's default).
const DATA_FILE_MB: usize = 100;
/// LeRobot's default video file size (one video per episode here, always below it).
const VIDEO_FILE_MB: usize = 200;
/// `info.json`'s data file template.
const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";
/// `info.json`'s video file template.
const VIDEO_PATH: &str = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4";

/// What to export and how.
#[derive(Debug, Clone, PartialEq)]
pub struct LeRobotOptions {
    /// Cameras of the dataset's task to render, one video feature each
    /// (`observation.images.NAME`); empty: a state-only dataset.
    pub cameras: Vec<String>,
    /// Video frame width (even).
    pub width: usize,
    /// Video frame height (even).
    pub height: usize,
    /// Export only the first this many demos (`None`: all).
    pub demos: Option<usize>,
    /// How the videos are encoded.
    pub codec: VideoCodec,
    /// Replace an existing output directory.
    pub overwrite: bool,
}

impl Default for LeRobotOptions {
    fn default() -> Self {
        Self {
            cameras: Vec::new(),
            width: 320,
            height: 240,
            demos: None,
            codec: VideoCodec::default(),
            overwrite: false,
        }
    }
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportReport {
    /// The dataset directory.
    pub out: PathBuf,
    /// Episodes (demos).
    pub episodes: usize,
    /// Rows (control steps) over all episodes.
    pub frames: usize,
    /// MP4 files.
    pub videos: usize,
    /// Data Parquet files.
    pub data_files: usize,
    /// Wall time (s).
    pub seconds: f64,
}

/// One episode's row of `meta/episodes`.
struct EpisodeRow {
    length: usize,
    data_file: usize,
    from: usize,
    seed: u64,
    success: bool,
}

/// The data rows not yet written to a file, and the statistics of every row so far.
struct Rows {
    dims: usize,
    state: Vec<f32>,
    action: Vec<f32>,
    reward: Vec<f32>,
    done: Vec<bool>,
    success: Vec<bool>,
    phase: Vec<i64>,
    active: Vec<i64>,
    timestamp: Vec<f32>,
    frame_index: Vec<i64>,
    episode_index: Vec<i64>,
    index: Vec<i64>,
    /// Per feature, in [`Rows::FEATURES`] order.
    stats: Vec<VectorStats>,
}

impl Rows {
    /// The non-video features in column order: (name, width; 0: the observation's).
    const FEATURES: [(&'static str, usize); 12] = [
        ("observation.state", 0),
        ("action", 7),
        ("next.reward", 1),
        ("next.done", 1),
        ("next.success", 1),
        ("phase", 1),
        ("active_object", 1),
        ("timestamp", 1),
        ("frame_index", 1),
        ("episode_index", 1),
        ("index", 1),
        ("task_index", 1),
    ];

    fn new(dims: usize) -> Self {
        Self {
            dims,
            state: Vec::new(),
            action: Vec::new(),
            reward: Vec::new(),
            done: Vec::new(),
            success: Vec::new(),
            phase: Vec::new(),
            active: Vec::new(),
            timestamp: Vec::new(),
            frame_index: Vec::new(),
            episode_index: Vec::new(),
            index: Vec::new(),
            stats: Self::FEATURES
                .iter()
                .map(|&(_, w)| VectorStats::new(if w == 0 { dims } else { w }))
                .collect(),
        }
    }

    /// Appends demo `episode`'s steps, the first with global index `first`.
    fn push_demo(&mut self, demo: &wiresort_dataset::Demo, episode: usize, first: usize) {
        for k in 0..demo.len() {
            let obs = demo.obs.row(k);
            let obs: Vec<f32> = obs.iter().copied().collect();
            let act: Vec<f32> = demo.actions.row(k).iter().copied().collect();
            let scalars = [
                demo.rewards[k],
                f32::from(demo.dones[k]),
                f32::from(demo.successes[k]),
                f32::from(demo.phase[k]),
                f32::from(demo.active[k]),
                k as f32 / CONTROL_HZ as f32,
                k as f32,
                episode as f32,
                (first + k) as f32,
                0.0,
            ];
            self.stats[0].push(&obs);
            self.stats[1].push(&act);
            for (s, v) in self.stats[2..].iter_mut().zip(scalars) {
                s.push(&[v]);
            }
            self.state.extend_from_slice(&obs);
            self.action.extend_from_slice(&act);
            self.reward.push(demo.rewards[k]);
            self.done.push(demo.dones[k] != 0);
            self.success.push(demo.successes[k] != 0);
            self.phase.push(i64::from(demo.phase[k]));
            self.active.push(i64::from(demo.active[k]));
            self.timestamp.push(scalars[5]);
            self.frame_index.push(k as i64);
            self.episode_index.push(episode as i64);
            self.index.push((first + k) as i64);
        }
    }

    /// Rows held.
    fn len(&self) -> usize {
        self.index.len()
    }

    /// Approximate bytes of the rows held.
    fn bytes(&self) -> usize {
        self.len() * (4 * (self.dims + 7) + 4 * 2 + 2 + 8 * 6)
    }

    /// Writes the rows held to `path` and empties them (the statistics stay).
    fn flush(&mut self, path: &Path) -> Result<(), ExportError> {
        let n = self.len();
        let columns = vec![
            ("observation.state".to_string(), f32_vectors(std::mem::take(&mut self.state), self.dims)),
            ("action".to_string(), f32_vectors(std::mem::take(&mut self.action), 7)),
            ("next.reward".to_string(), f32s(std::mem::take(&mut self.reward))),
            ("next.done".to_string(), bools(std::mem::take(&mut self.done))),
            ("next.success".to_string(), bools(std::mem::take(&mut self.success))),
            ("phase".to_string(), i64s(std::mem::take(&mut self.phase))),
            ("active_object".to_string(), i64s(std::mem::take(&mut self.active))),
            ("timestamp".to_string(), f32s(std::mem::take(&mut self.timestamp))),
            ("frame_index".to_string(), i64s(std::mem::take(&mut self.frame_index))),
            ("episode_index".to_string(), i64s(std::mem::take(&mut self.episode_index))),
            ("index".to_string(), i64s(std::mem::take(&mut self.index))),
            ("task_index".to_string(), i64s(vec![0; n])),
        ];
        write_parquet(path, columns, &[])
    }
}

/// The cameras an export of `src` renders unless told otherwise: its task's default camera.
pub fn default_cameras(src: &DemoFile) -> Vec<String> {
    vec![src.meta().env_config.task.cameras()[0].name.to_string()]
}

/// `chunk-CCC/file-FFF` of file number `i`.
fn chunk_file(i: usize) -> String {
    format!("chunk-{:03}/file-{:03}", i / CHUNK_SIZE, i % CHUNK_SIZE)
}

/// The video feature of camera `name`.
fn video_key(name: &str) -> String {
    format!("observation.images.{name}")
}

/// Exports the first `opts.demos` demos of `src` (all by default) into the LeRobotDataset v3.0
/// directory `out`, built beside it under a temporary name and renamed into place when
/// complete (an interrupted export leaves no directory that looks complete). `on_episode(done,
/// total)` sees every finished episode.
pub fn export_lerobot(
    src: &DemoFile,
    out: &Path,
    opts: &LeRobotOptions,
    on_episode: &dyn Fn(usize, usize),
) -> Result<ExportReport, ExportError> {
    let started = Instant::now();
    let meta = src.meta();
    let task = meta.env_config.task;
    if opts.width < 16 || opts.height < 16 || !opts.width.is_multiple_of(2) || !opts.height.is_multiple_of(2)
    {
        return Err(ExportError::Options(format!(
            "video size {}x{}: width and height must be even and at least 16 (H.264 in yuv420p)",
            opts.width, opts.height
        )));
    }
    let views = opts
        .cameras
        .iter()
        .map(|c| {
            task.camera_view(Some(c))
                .map_err(|e| ExportError::Options(format!("{}: {e}", src.path().display())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(c) =
        opts.cameras.iter().enumerate().find_map(|(i, c)| opts.cameras[..i].contains(c).then_some(c))
    {
        return Err(ExportError::Options(format!("camera `{c}` is named twice")));
    }
    let episodes = opts.demos.map_or(src.len(), |k| k.min(src.len()));
    if episodes == 0 {
        return Err(ExportError::Options(format!("{}: no demos to export", src.path().display())));
    }
    if !views.is_empty() {
        opts.codec.check()?;
    }
    if out.exists() && !opts.overwrite {
        return Err(OutputError::Exists {
            path: out.to_path_buf(),
            reason: format!("exists; give {} to replace it", wiresort_io::options::FORCE),
        }
        .into());
    }
    let tmp = TempPath::new(out)?;
    let root = tmp.path().to_path_buf();
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e: std::io::Error| ExportError::Output(OutputError::Io { path: p, message: e.to_string() })
    };
    std::fs::create_dir_all(&root).map_err(io(&root))?;

    #[cfg(feature = "render")]
    let mut scene = if views.is_empty() {
        None
    } else {
        let env = wiresort_env::WireSortEnv::new(meta.env_config.clone())
            .map_err(|e| ExportError::Frame { demo: 0, message: e.to_string() })?;
        let cams = crate::frames::Cameras::new(&env, &views, opts.width, opts.height)
            .map_err(|message| ExportError::Frame { demo: 0, message })?;
        Some((env, cams))
    };
    #[cfg(not(feature = "render"))]
    if !views.is_empty() {
        return Err(ExportError::Options(
            "this wiresort was built without the `render` feature: export without cameras, or rebuild with it".into(),
        ));
    }

    let dims = meta.obs_layout.dim();
    let mut rows = Rows::new(dims);
    let mut image_stats = vec![ImageStats::new(); views.len()];
    let mut eps: Vec<EpisodeRow> = Vec::with_capacity(episodes);
    let (mut data_file, mut frames, mut videos) = (0usize, 0usize, 0usize);
    for i in 0..episodes {
        let demo = src.demo(i)?;
        if demo.obs.ncols() != dims {
            return Err(ExportError::Options(format!(
                "{}: demo_{i} has {} observation values, the index map {dims}",
                src.path().display(),
                demo.obs.ncols()
            )));
        }
        rows.push_demo(&demo, i, frames);
        #[cfg(feature = "render")]
        if let Some((env, cams)) = scene.as_mut() {
            let mut writers = opts
                .cameras
                .iter()
                .map(|c| {
                    let path = root.join("videos").join(video_key(c)).join(format!("{}.mp4", chunk_file(i)));
                    std::fs::create_dir_all(path.parent().expect("has a parent")).map_err(io(&path))?;
                    crate::video::Mp4Writer::start(&opts.codec, &path, opts.width, opts.height, CONTROL_HZ)
                })
                .collect::<Result<Vec<_>, _>>()?;
            for k in 0..demo.len() {
                let state: Vec<f64> = demo.states.row(k).iter().copied().collect();
                let images = cams.render_state(env, &state).map_err(|message| ExportError::Frame {
                    demo: i,
                    message: format!("step {k}: {message}"),
                })?;
                for ((w, s), rgb) in writers.iter_mut().zip(&mut image_stats).zip(&images) {
                    w.push(rgb)?;
                    s.push(rgb);
                }
            }
            for w in writers {
                w.finish()?;
                videos += 1;
            }
        }
        eps.push(EpisodeRow {
            length: demo.len(),
            data_file,
            from: frames,
            seed: demo.seed,
            success: demo.success,
        });
        frames += demo.len();
        if rows.bytes() >= DATA_FILE_MB * 1_000_000 {
            rows.flush(&root.join("data").join(format!("{}.parquet", chunk_file(data_file))))?;
            data_file += 1;
        }
        on_episode(i + 1, episodes);
    }
    if rows.len() > 0 {
        rows.flush(&root.join("data").join(format!("{}.parquet", chunk_file(data_file))))?;
        data_file += 1;
    }

    let instruction = task.instruction(meta.env_config.objects);
    write_episodes(&root, &eps, &opts.cameras, &instruction)?;
    write_tasks(&root, &instruction)?;
    let info = info_json(src, opts, episodes, frames);
    let mut stats = serde_json::Map::new();
    for ((name, _), s) in Rows::FEATURES.iter().zip(rows.stats.iter_mut()) {
        stats.insert((*name).to_string(), s.summary());
    }
    for (c, s) in opts.cameras.iter().zip(&image_stats) {
        stats.insert(video_key(c), s.summary());
    }
    for (name, v) in [("info.json", info), ("stats.json", Value::Object(stats))] {
        let path = root.join("meta").join(name);
        let text = serde_json::to_string_pretty(&v).expect("JSON");
        std::fs::write(&path, text + "\n").map_err(io(&path))?;
    }
    let out = tmp.commit_as(if opts.overwrite { Existing::Replace } else { Existing::Refuse })?;
    Ok(ExportReport {
        out,
        episodes,
        frames,
        videos,
        data_files: data_file,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// `meta/episodes/chunk-000/file-000.parquet`: where each episode's rows and videos are.
fn write_episodes(
    root: &Path,
    eps: &[EpisodeRow],
    cameras: &[String],
    task: &str,
) -> Result<(), ExportError> {
    let n = eps.len();
    let col =
        |f: &dyn Fn(usize, &EpisodeRow) -> i64| i64s(eps.iter().enumerate().map(|(i, e)| f(i, e)).collect());
    let mut columns = vec![
        ("episode_index".to_string(), col(&|i, _| i as i64)),
        ("tasks".to_string(), string_lists(&vec![vec![task.to_string()]; n])),
        ("length".to_string(), col(&|_, e| e.length as i64)),
        ("data/chunk_index".to_string(), col(&|_, e| (e.data_file / CHUNK_SIZE) as i64)),
        ("data/file_index".to_string(), col(&|_, e| (e.data_file % CHUNK_SIZE) as i64)),
        ("dataset_from_index".to_string(), col(&|_, e| e.from as i64)),
        ("dataset_to_index".to_string(), col(&|_, e| (e.from + e.length) as i64)),
    ];
    for c in cameras {
        let key = video_key(c);
        columns.push((format!("videos/{key}/chunk_index"), col(&|i, _| (i / CHUNK_SIZE) as i64)));
        columns.push((format!("videos/{key}/file_index"), col(&|i, _| (i % CHUNK_SIZE) as i64)));
        columns.push((format!("videos/{key}/from_timestamp"), f64s(vec![0.0; n])));
        columns.push((
            format!("videos/{key}/to_timestamp"),
            f64s(eps.iter().map(|e| e.length as f64 / f64::from(CONTROL_HZ)).collect()),
        ));
    }
    columns.push(("meta/episodes/chunk_index".to_string(), i64s(vec![0; n])));
    columns.push(("meta/episodes/file_index".to_string(), i64s(vec![0; n])));
    columns.push(("wiresort/seed".to_string(), u64s(eps.iter().map(|e| e.seed).collect())));
    columns.push(("wiresort/success".to_string(), bools(eps.iter().map(|e| e.success).collect())));
    write_parquet(&root.join("meta/episodes").join(format!("{}.parquet", chunk_file(0))), columns, &[])
}

/// `meta/tasks.parquet`: a pandas frame indexed by the task string, column `task_index`.
fn write_tasks(root: &Path, task: &str) -> Result<(), ExportError> {
    let pandas = json!({
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": null, "field_name": null, "pandas_type": "unicode", "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": null, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
        ],
        "creator": {"library": "wiresort", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.3"
    });
    write_parquet(
        &root.join("meta/tasks.parquet"),
        vec![
            ("task_index".to_string(), i64s(vec![0])),
            ("__index_level_0__".to_string(), strings(vec![task.to_string()])),
        ],
        &[("pandas", pandas.to_string())],
    )
}

/// `meta/info.json`.
fn info_json(src: &DemoFile, opts: &LeRobotOptions, episodes: usize, frames: usize) -> Value {
    let meta = src.meta();
    let scalar = |dtype: &str| json!({"dtype": dtype, "shape": [1], "names": null});
    let mut features = serde_json::Map::new();
    features.insert(
        "observation.state".into(),
        json!({"dtype": "float32", "shape": [meta.obs_layout.dim()], "names": meta.obs_layout.column_names()}),
    );
    features.insert("action".into(), json!({"dtype": "float32", "shape": [7], "names": ACTION_NAMES}));
    for (name, dtype) in [
        ("next.reward", "float32"),
        ("next.done", "bool"),
        ("next.success", "bool"),
        ("phase", "int64"),
        ("active_object", "int64"),
    ] {
        features.insert(name.into(), scalar(dtype));
    }
    for c in &opts.cameras {
        features.insert(
            video_key(c),
            json!({
                "dtype": "video",
                "shape": [opts.height, opts.width, 3],
                "names": ["height", "width", "channels"],
                "info": {
                    "video.height": opts.height, "video.width": opts.width, "video.codec": "h264",
                    "video.pix_fmt": "yuv420p", "video.is_depth_map": false, "video.fps": CONTROL_HZ,
                    "video.channels": 3, "has_audio": false
                }
            }),
        );
    }
    features.insert("timestamp".into(), scalar("float32"));
    for name in ["frame_index", "episode_index", "index", "task_index"] {
        features.insert(name.into(), scalar("int64"));
    }
    let phases: Vec<&str> = wiresort_oracle::Phase::ALL.iter().map(|p| p.name()).collect();
    json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "panda",
        "total_episodes": episodes,
        "total_frames": frames,
        "total_tasks": 1,
        "chunks_size": CHUNK_SIZE,
        "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": VIDEO_FILE_MB,
        "fps": CONTROL_HZ,
        "splits": {"train": format!("0:{episodes}")},
        "data_path": DATA_PATH,
        "video_path": if opts.cameras.is_empty() { Value::Null } else { VIDEO_PATH.into() },
        "features": features,
        "wiresort": {
            "source": src.path().file_name().map(|n| n.to_string_lossy().into_owned()),
            "seed": meta.seed,
            "order_mode": meta.order_mode,
            "action_noise": meta.action_noise,
            "env_config": meta.env_config.resolved(),
            "env_config_hash": meta.env_config_hash,
            "oracle_version": meta.oracle_version,
            "sim_version": meta.sim_version,
            "wiresort_version": env!("CARGO_PKG_VERSION"),
            "obs_index_map": meta.obs_layout.to_json(),
            "phases": phases,
            "cameras": opts.cameras,
        }
    })
}
