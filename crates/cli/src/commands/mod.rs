//! One module per command group.

pub mod bench;
pub mod dataset;
pub mod demo;
pub mod env;
pub mod learn;
pub mod oracle;
pub mod phase;
pub mod pipeline;
pub mod render;
pub mod report;
pub mod rl;
pub mod run_dir;
pub mod sweep;

/// `base` with the fields of the JSON object in the file `path` replaced (unknown or invalid
/// fields are errors naming the file; `what` names the config in the message).
pub fn overlay_json<T: serde::Serialize + serde::de::DeserializeOwned>(
    base: T,
    path: &std::path::Path,
    what: &str,
) -> anyhow::Result<T> {
    use anyhow::Context;
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let over: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let Some(over) = over.as_object() else {
        anyhow::bail!("{}: expected a JSON object of {what} fields", path.display())
    };
    wiresort_env::config::overlay(&base, over)
        .with_context(|| format!("{}: invalid {what} config", path.display()))
}
