//! The one resolver of a task configuration: what a front end was given (a `--config` file, a
//! Python keyword, a `--objects` flag, a checkpoint's config moved to another object count)
//! becomes an [`EnvConfig`] with every field it left out at the task's default *for the final
//! object count* — the horizon, the sticks' goal clearance, the wire comb and the object
//! regions all follow N. Every front end goes through [`EnvConfig::resolve`], so the same
//! request gives the same configuration whichever way it was spelled.

use serde_json::{Map, Value};

use crate::cable_config::TaskKind;
use crate::config::EnvConfig;
use crate::error::ConfigError;

/// The keys that name the object count: the neutral `objects` and the task-specific spellings
/// (`sticks`, `wires`), all accepted everywhere.
pub const COUNT_KEYS: [&str; 3] = ["objects", "sticks", "wires"];

/// The JSON key the object count is written under in resolved configs, datasets and
/// checkpoints: `sticks`, so that files written before `objects` existed keep their bytes and
/// hashes.
pub const COUNT_KEY_WRITTEN: &str = "sticks";

/// Sets the object count of `fields` to `objects` (under `objects`, whichever spelling was
/// there): how a front end's count option overrides a file's count.
pub fn set_count(fields: &mut Map<String, Value>, objects: usize) {
    for k in COUNT_KEYS {
        fields.remove(k);
    }
    fields.insert("objects".into(), Value::from(objects));
}

/// `fields` with `overrides` merged in: objects merge key by key (so `{"cables": {"length":
/// 0.3}}` changes one field of the wire section and keeps the others), any other value replaces.
pub fn merge(fields: &mut Map<String, Value>, overrides: &Map<String, Value>) {
    for (k, v) in overrides {
        match (fields.get_mut(k), v) {
            (Some(Value::Object(a)), Value::Object(b)) => merge(a, b),
            _ => {
                fields.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The fields of `value` that differ from `default` (objects compared key by key): what a user
/// set, given a configuration with every field explicit.
fn diff(value: &Map<String, Value>, default: &Map<String, Value>) -> Map<String, Value> {
    let mut out = Map::new();
    for (k, v) in value {
        match (v, default.get(k)) {
            (Value::Object(a), Some(Value::Object(b))) => {
                let d = diff(a, b);
                if !d.is_empty() {
                    out.insert(k.clone(), Value::Object(d));
                }
            }
            (v, Some(d)) if v == d => {}
            (v, _) => {
                out.insert(k.clone(), v.clone());
            }
        }
    }
    out
}

fn as_object(v: Value) -> Map<String, Value> {
    match v {
        Value::Object(m) => m,
        _ => unreachable!("an EnvConfig serialises to a JSON object"),
    }
}

/// The object count of `fields` and the key it was given under, removed from `fields`.
fn take_count(fields: &mut Map<String, Value>) -> Result<Option<(usize, &'static str)>, ConfigError> {
    let given: Vec<&'static str> = COUNT_KEYS.into_iter().filter(|k| fields.contains_key(*k)).collect();
    if let [a, b, ..] = given[..] {
        return Err(ConfigError::Invalid {
            field: a.into(),
            reason: format!("the object count is given twice, as `{a}` and as `{b}`: give one"),
        });
    }
    let Some(key) = given.first().copied() else { return Ok(None) };
    let v = fields.remove(key).expect("present");
    match v.as_u64() {
        Some(n) => Ok(Some((usize::try_from(n).unwrap_or(usize::MAX), key))),
        None => Err(ConfigError::Invalid { field: key.into(), reason: format!("{v} is not a whole number") }),
    }
}

impl EnvConfig {
    /// The configuration a user asked for with `fields` (any `EnvConfig` fields, the object count
    /// under any of [`COUNT_KEYS`]), the task `task` unless `fields` names one, and one object
    /// unless `fields` gives a count. Every field left out takes the task's default for the
    /// final count. Unknown keys and impossible values are errors naming the key as given.
    pub fn resolve(task: TaskKind, fields: &Map<String, Value>) -> Result<Self, ConfigError> {
        let mut fields = fields.clone();
        let count = take_count(&mut fields)?;
        let task = match fields.get("task") {
            Some(t) => serde_json::from_value(t.clone())
                .map_err(|e| ConfigError::Invalid { field: "task".into(), reason: e.to_string() })?,
            None => task,
        };
        let (objects, key) = count.unwrap_or((1, "objects"));
        let named = |e: ConfigError| match e {
            ConfigError::Invalid { field, reason } if field == "objects" => {
                ConfigError::Invalid { field: key.into(), reason }
            }
            e => e,
        };
        // The defaults of a count out of range are those of one object; validation then names
        // the count.
        let base = Self::for_task(task, objects.clamp(1, wiresort_sim::mjcf::MAX_STICKS));
        let mut v = as_object(serde_json::to_value(&base).map_err(|e| ConfigError::Parse(e.to_string()))?);
        merge(&mut v, &fields);
        v.insert(COUNT_KEY_WRITTEN.into(), Value::from(objects));
        let c: Self =
            serde_json::from_value(Value::Object(v)).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate().map_err(named)?;
        Ok(c)
    }

    /// This configuration with `objects` objects: every field still at the task's default for
    /// the current count follows the new count (horizon, goal clearance, comb, regions); a field
    /// set away from its default is kept (and must suit the new count).
    pub fn with_objects(&self, objects: usize) -> Result<Self, ConfigError> {
        let enc = |c: &Self| -> Result<Map<String, Value>, ConfigError> {
            Ok(as_object(serde_json::to_value(c.resolved()).map_err(|e| ConfigError::Parse(e.to_string()))?))
        };
        let mut fields = diff(&enc(self)?, &enc(&Self::for_task(self.task, self.objects))?);
        set_count(&mut fields, objects);
        Self::resolve(self.task, &fields)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Comb;

    fn fields(json: &str) -> Map<String, Value> {
        serde_json::from_str(json).unwrap()
    }

    fn written(c: &EnvConfig) -> String {
        serde_json::to_string(&c.resolved()).unwrap()
    }

    #[test]
    fn a_count_given_apart_from_a_file_takes_that_counts_defaults() {
        // An N = 2 wire file (comb and horizon left out) asked for three wires is the three-wire
        // task: solid comb, its horizon — as `--task cables --wires 3` alone gives.
        let mut f = fields(r#"{"task": "cables", "wires": 2}"#);
        set_count(&mut f, 3);
        let c = EnvConfig::resolve(TaskKind::Sticks, &f).unwrap();
        assert_eq!(c.cable_task().comb, Comb::Solid);
        assert_eq!(written(&c), written(&EnvConfig::for_cables(3)));
        // A setting the file gives is kept, nested ones key by key.
        let f = fields(r#"{"task": "cables", "objects": 3, "horizon": 700, "cables": {"length": 0.3}}"#);
        let c = EnvConfig::resolve(TaskKind::Sticks, &f).unwrap();
        assert_eq!((c.horizon, c.cable_task().length, c.cable_task().comb), (700, 0.3, Comb::Solid));
    }

    #[test]
    fn every_spelling_of_the_count_resolves_alike_and_files_keep_their_bytes() {
        for task in [TaskKind::Sticks, TaskKind::Cables] {
            for n in 1..=4 {
                let want = written(&EnvConfig::for_task(task, n));
                for key in COUNT_KEYS {
                    let f = fields(&format!(r#"{{"task": "{}", "{key}": {n}}}"#, task.name()));
                    assert_eq!(written(&EnvConfig::resolve(TaskKind::Sticks, &f).unwrap()), want, "{key}");
                }
                let text = format!(r#"{{"task": "{}", "sticks": {n}}}"#, task.name());
                assert_eq!(written(&EnvConfig::from_json(&text).unwrap()), want);
                assert!(want.contains(&format!(r#""sticks":{n}"#)), "the count is written as before: {want}");
            }
        }
    }

    #[test]
    fn a_bad_count_is_named_as_the_user_spelled_it() {
        let e = EnvConfig::resolve(TaskKind::Cables, &fields(r#"{"wires": 9}"#)).unwrap_err();
        assert!(e.to_string().contains("`wires`") && e.to_string().contains("1..=8"), "{e}");
        let e = EnvConfig::resolve(TaskKind::Cables, &fields(r#"{"wires": 2, "sticks": 2}"#)).unwrap_err();
        assert!(e.to_string().contains("given twice"), "{e}");
        let e = EnvConfig::resolve(TaskKind::Sticks, &fields(r#"{"objects": "two"}"#)).unwrap_err();
        assert!(e.to_string().contains("`objects`") && e.to_string().contains("whole number"), "{e}");
        let e = EnvConfig::resolve(TaskKind::Sticks, &fields(r#"{"cables": {"lenght": 0.3}}"#)).unwrap_err();
        assert!(e.to_string().contains("lenght"), "{e}");
    }

    #[test]
    fn moving_a_config_to_another_count_keeps_only_what_was_set() {
        for task in [TaskKind::Sticks, TaskKind::Cables] {
            let moved = EnvConfig::for_task(task, 2).with_objects(3).unwrap();
            assert_eq!(written(&moved), written(&EnvConfig::for_task(task, 3)), "{task:?}");
        }
        let set = EnvConfig { horizon: 700, seed: 5, ..EnvConfig::for_sticks(2) };
        let moved = set.with_objects(3).unwrap();
        assert_eq!((moved.horizon, moved.seed, moved.goal_clearance), (700, 5, 0.02));
        assert_eq!(moved.goal_regions().len(), 3, "default regions follow the count");
        let custom = EnvConfig {
            goal_regions: Some(EnvConfig::for_sticks(2).goal_regions()),
            ..EnvConfig::for_sticks(2)
        };
        let custom = EnvConfig {
            goal_regions: Some(vec![custom.goal_regions()[1], custom.goal_regions()[0]]),
            ..custom
        };
        let e = custom.with_objects(3).unwrap_err();
        assert!(e.to_string().contains("goal_regions"), "set regions are kept and must fit: {e}");
    }
}
